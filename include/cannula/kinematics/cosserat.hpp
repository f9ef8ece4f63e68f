#pragma once
/// \file
/// The Cosserat-rod torsion model (docs/model.md section 8): every tube twists along its whole
/// length.
///
/// Selected by `torsion: cosserat` (TorsionModel::Cosserat); forwardKinematics, solveAt,
/// computeShape, stabilityMargin(model, data, psi), the Jacobians, followPath, IK and planning
/// dispatch to the functions here, so callers use the same interface for every model.
///
/// Equations (unloaded; psi_i(s) the angle of tube i in the rotation-minimising backbone frame,
/// m_i(s) its torsional moment, N m; G_i the torsional stiffness G J of the tube, multiplied by
/// CosseratSettings::curved_torsion_scale from its first curved section on):
///
///     psi_i' = m_i / G_i,      m_i' = k_i kappa_i (u_x sin psi_i - u_y cos psi_i),
///     u      = (1/K) sum_k k_k kappa_k (cos psi_k, sin psi_k)        (the common curvature)
///
/// Only tubes with a curved section are unknowns ("free" tubes); a straight tube never feels a
/// torque (kappa = 0), so psi = alpha for it, as in the seed model.
///
/// Boundary conditions and the rule for transitions at or behind s = 0: the part of a tube
/// behind the base (s < 0) lies inside the actuation unit, held straight, so it carries a
/// constant moment and twists uniformly. With sigma_i = p_i + first_curve_offset_i the arc
/// length where the tube's first curved section begins and L_i its transmission length (from the
/// actuator to that point), the twist between the actuator and s = 0 is
///
///     psi_i(0) = alpha_i + B_i m_i(0),
///     B_i = (L_i - max(sigma_i, 0)) / (G J)_i + max(-sigma_i, 0) / (scale (G J)_i),
///
/// the compliance of the transmission in front of the curve (the part of it at s >= 0 is
/// integrated) plus that of the curved part already behind the base. A transition exactly at
/// s = 0 counts as behind the base (the derivatives there are those for retracting, as in
/// links.hpp). At each free tube's distal end m_i = 0 (no torque): the residual of the shooting.
///
/// The unknown of the shooting, and the `psi` every interface reports for this model: x_i, the
/// angle of tube i where its first curved section begins (the end of its transmission),
/// x_i = alpha_i + L_i m_i(0) / (G J)_i. Under the seed model psi is the same angle (constant over
/// the curved part there), so both models report comparable states, and x is a one-to-one
/// function of the base moments for every configuration.
///
/// Integration: the links are integrated one after the other, restarting at every transition
/// point. Where at most one curved tube is present the moments are constant and the solution is
/// exact (a helix or an arc). Where two or more curved tubes interact, classical RK4 on (psi, m)
/// and a 4th-order Magnus (Simpson) step for the frame, with steps on a grid anchored at s = 0
/// of spacing h_j = min(max_step, 1 / (steps_per_radian omega_j), 2.5 / (steps_per_radian
/// kappa_j)), omega_j^2 = max_i (k_i |kappa_i| / (K_j G_i)) sum_{k != i} k_k |kappa_k| (the
/// torsional wave number of the link) and kappa_j the largest curvature the link can have. A
/// grid anchored at s = 0 makes the result continuous in the translations (a transition that
/// crosses a grid point only splits a step). cosseratErrorEstimate reports the error.
///
/// Shooting: Newton's method on x, safeguarded with the energy of the rods along the shooting
/// trajectories, like the seed's solver. In the distal angles that energy's gradient is r (the
/// distal moments) and its Hessian (dr/dx) P^{-1} (P = d psi(distal)/dx). Where that Hessian is
/// positive definite the step is Newton's; elsewhere its eigenvalues are mirrored and floored
/// (a descent direction; at a saddle, the most negative curvature). Steps are backtracked on the
/// energy (Armijo); a step cut hard, as just past a fold, also probes the softest mode in both
/// senses. Below 1e-4 rad energy comparisons are at round-off, so a Newton step that halves the
/// residual is taken whole; the last one, once the observed quadratic rate puts its error below
/// the tolerance, is applied to first order through the stored sensitivities. The iteration so
/// goes to equilibria stable in the distal angles. A snap shows as the shooting Jacobian dr/dx
/// going singular.
///
/// Conjugate points (docs/model.md, section 10): stability in the distal angles is stability
/// only while P(s) = d psi(s) / dx, the Jacobi fields of the rods from their actuators, stays
/// invertible from the base to the distal end. Where det P(s) vanishes in between (a conjugate
/// point: long, strongly interacting curved overlaps) the equilibrium is unstable whatever H
/// says; where H is positive definite it is a minimum of the shooting's energy in x, so Newton's
/// method started near it stays there. The solver then restarts from x moved along the Jacobi
/// field that vanishes at the conjugate point (by 0.5 to 4 rad, both senses) and returns the
/// stable equilibrium of lowest energy it finds; without one, the first equilibrium, with the
/// margin -1. The iteration count adds the restarts' (each has the full max_iterations). Within
/// links of interacting tubes the test sees sign changes of det P between integration steps, so
/// not a conjugate point of even multiplicity (docs/model.md, section 10).
///
/// Stability margin: the smallest eigenvalue of D^{-1/2} H D^{-1/2}, H the Hessian of the energy
/// with respect to the tubes' distal angles (H = (dr/dx) P^{-1}, symmetrised) and D_i the total
/// torsional stiffness of tube i from its actuator to its distal end. 1 without interaction, 0 at
/// a snap, negative when unstable, exactly -1 at an equilibrium with a conjugate point (a flag,
/// not a distance to the snap); with torsionally rigid curved parts it is the seed's margin.
/// Unlike the seed's it can exceed 1 slightly (by 0.2 % for the seed prototype at rest): in
/// distal angles a common rotation of all tubes is not exactly free of interaction when the
/// twist is distributed.
///
/// Thread safety: like the rest of the kinematics, per-call state lives in the Cosserat
/// workspace of a KinematicsData (an opaque implementation type); the model's constants are
/// computed once in the RobotModel (RobotModel::cosseratConstants).

#include <Eigen/Geometry>
#include <memory>

#include "cannula/kinematics/equilibrium.hpp"
#include "cannula/kinematics/links.hpp"
#include "cannula/kinematics/robot_model.hpp"
#include "cannula/kinematics/types.hpp"

namespace cannula::kinematics {

struct KinematicsData;

namespace detail {

struct CosseratWorkspace;

/// Owns the Cosserat model's per-call workspace (an implementation type, defined in the
/// library's sources) inside a KinematicsData. The workspace exists only in the data of a robot
/// under TorsionModel::Cosserat (the KinematicsData constructor allocates it); under the other
/// models the handle stays empty, so their data carry no Cosserat buffers. A value type: copying
/// deep-copies the workspace (one allocation; none for an empty handle), so a copied
/// KinematicsData is independent of its source; moving transfers it without allocating and
/// leaves the source empty (a moved-from KinematicsData may only be assigned to or destroyed).
class CosseratWorkspaceHandle {
 public:
  CosseratWorkspaceHandle();  ///< empty: no workspace
  /// Gives the handle a fresh, empty workspace (the previous one, if any, is dropped).
  void allocate();
  ~CosseratWorkspaceHandle();
  CosseratWorkspaceHandle(const CosseratWorkspaceHandle& other);
  CosseratWorkspaceHandle& operator=(const CosseratWorkspaceHandle& other);
  CosseratWorkspaceHandle(CosseratWorkspaceHandle&& other) noexcept;
  CosseratWorkspaceHandle& operator=(CosseratWorkspaceHandle&& other) noexcept;

  /// Access keeps the constness of the owner: a const KinematicsData reads its workspace only.
  CosseratWorkspace& operator*() { return *workspace_; }
  const CosseratWorkspace& operator*() const { return *workspace_; }
  CosseratWorkspace* operator->() { return workspace_.get(); }
  const CosseratWorkspace* operator->() const { return workspace_.get(); }
  /// Whether the handle holds a workspace (allocate() was called).
  bool allocated() const { return workspace_ != nullptr; }

 private:
  std::unique_ptr<CosseratWorkspace> workspace_;
};

}  // namespace detail

/// Solves the shooting problem at the translations and rotations of q, from the start psi0
/// (one entry per tube; entries of straight tubes are ignored, they are alpha). Fills the
/// workspace of data (links and the last integration) and data.links (the links at q, copied
/// into their reserved capacity). Precondition: q within the limits, the
/// model under TorsionModel::Cosserat.
SolveResult solveCosserat(const RobotModel& model, KinematicsData& data, const Configuration& q,
                          const TubeVector& psi0, const SolverOptions& options);

/// The shape (data.pieces, link_curvature, link_frames) and the tip pose for
/// psi at the configuration of the last solveCosserat on data. The pieces: every link where
/// curved tubes interact is split at its integration steps, a helix link where its bending
/// plane turns by 0.05 rad; each piece carries the curvature at its middle, and its end frame is
/// the integrator's (consumers that draw a piece as an arc are off by at most about
/// h^3 |u| |u'| inside it, well below a micrometre for the shipped robots).
Eigen::Isometry3d cosseratShape(const RobotModel& model, KinematicsData& data,
                                const TubeVector& psi);

/// The stability margin of the file comment at psi (the configuration of the last solve).
double cosseratMargin(const RobotModel& model, KinematicsData& data, const TubeVector& psi);

/// dpsi/dq (n x 2n) at psi = data.psi (implicit differentiation of the shooting residual);
/// false at a singular shooting Jacobian or an unstable state.
bool cosseratEquilibriumJacobian(const RobotModel& model, KinematicsData& data,
                                 EquilibriumJacobian& dpsi_dq);

/// Spatial-frame Jacobian pieces of the frame at arc length s (m) or at the tip (s < 0): rows
/// 0-2 the point's velocity, rows 3-5 the angular velocity, base frame, 2n columns, for the
/// state of data (cosseratShape called at data.psi). The tip includes the roll of the
/// innermost tube and the motion of the tip's transition. Returns false where dpsi/dq does not
/// exist.
/// `frame` (when not null) receives the backbone frame at s (at the tip: the tool frame).
bool cosseratFrameJacobian(const RobotModel& model, KinematicsData& data, double s, Jacobian& J,
                           Eigen::Isometry3d* frame = nullptr);

/// An estimate of the integration error of the tip position (m) at q on the branch of psi:
/// the difference between the solution at the model's resolution and at twice it, times 16/15
/// (Richardson, RK4). 0 for the other models. Throws cannula::Error when q breaks the limits.
double cosseratErrorEstimate(const RobotModel& model, const Configuration& q,
                             const TubeVector& psi);

}  // namespace cannula::kinematics
