#pragma once
/// \file
/// The OMPL state space over the tube joints (this header includes OMPL; the kinematics and
/// environment headers do not).
///
/// Coordinates: a RealVectorStateSpace of dimension 2n in the order of
/// kinematics::Configuration::toVector(), q = (p_0, alpha_0, p_1, alpha_1, ...), metres and
/// radians. Rotations are plain bounded reals: with torsional windup alpha and alpha + 2 pi are
/// different states, which OMPL's SO2 space (wrapping at +-pi) cannot express.
///
/// Bounds: p_i in [-length_i, 0]; alpha_i in the tube's rotation limits, or in
/// [-default_rotation_range, default_rotation_range] where the robot file gives none.
/// satisfiesBounds() is the full joint-limit check (telescoping order included),
/// enforceBounds() projects into it (kinematics::projectToLimits), and the default sampler only
/// draws configurations inside the telescoping limits.
///
/// Distance: a weighted Euclidean norm,
///     d(q, q')^2 = sum_i (p_i - p'_i)^2 + (w_i (alpha_i - alpha'_i))^2,
/// in metres. w_i (m/rad), the rotation weight of tube i, is how far one radian of that tube's
/// rotation can move a point of the backbone: the lateral offset (1 - cos(kappa l)) / kappa of the
/// end of its curved part (curvature kappa, arc length l, summed over its curved sections'
/// offsets), at least `min_rotation_weight` (a straight tube's rotation moves nothing, but a
/// zero weight would make distinct states distance 0 apart). So a translation of 1 mm and a
/// rotation that swings the tube's curved end by 1 mm count the same. It is a norm, so the
/// metric laws hold; interpolation is linear in q (the straight joint-space motion the motion
/// validator checks).
///
/// Thread safety: as OMPL state spaces: const methods may be called concurrently; the sampler
/// is per thread (OMPL allocates one per planner thread).
#include <ompl/base/spaces/RealVectorStateSpace.h>

#include <atomic>
#include <cstdint>
#include <vector>

#include "cannula/kinematics/robot_model.hpp"

namespace cannula::planning {

class JointStateSpace : public ompl::base::RealVectorStateSpace {
 public:
  struct Options {
    /// Rotation bound (rad) for tubes without rotation limits in the robot file.
    double default_rotation_range = 2.0 * 3.14159265358979323846;
    /// Smallest rotation weight (m/rad).
    double min_rotation_weight = 1e-3;
    /// Share of uniform samples drawn with the tubes from a random one on flush with the tube
    /// around it (0: fully retracted), see JointStateSampler.
    double retraction_bias = 0.5;
  };
  /// Throws cannula::Error on non-positive options. The model must outlive the space.
  explicit JointStateSpace(const kinematics::RobotModel& model);
  JointStateSpace(const kinematics::RobotModel& model, const Options& options);

  const kinematics::RobotModel& model() const { return model_; }
  /// w_i (m/rad) of the file comment, one per tube.
  const std::vector<double>& rotationWeights() const { return weights_; }
  double retractionBias() const { return retraction_bias_; }

  /// Seeds the samplers allocated from now on: the k-th gets a seed derived from (seed, k), so
  /// a single-threaded planning run is repeatable even while other threads use OMPL's random
  /// numbers (OMPL's own seeding goes through one global generator). 0 (the default): OMPL's
  /// seeding.
  void setSamplerSeed(std::uint64_t seed);
  /// The seed for the next sampler (0 when none was set). Thread safe.
  std::uint64_t nextSamplerSeed() const;

  kinematics::Configuration toConfiguration(const ompl::base::State* state) const;
  /// Throws cannula::Error when q has the wrong size.
  void fromConfiguration(const kinematics::Configuration& q, ompl::base::State* state) const;

  double distance(const ompl::base::State* a, const ompl::base::State* b) const override;
  double getMaximumExtent() const override;
  double getMeasure() const override;
  bool satisfiesBounds(const ompl::base::State* state) const override;
  void enforceBounds(ompl::base::State* state) const override;
  ompl::base::StateSamplerPtr allocDefaultStateSampler() const override;
  /// The default projection (KPIECE, BKPIECE, STRIDE): OMPL's own for a real vector space, a
  /// random linear projection to max(2, ceil(ln dimension)) dimensions with its columns scaled
  /// by the bounds, but drawn from a fixed seed: OMPL draws it from its process-wide generator,
  /// seeded from the clock, so those planners differed from run to run with one seed. Spaces of
  /// dimension 2 or less keep OMPL's identity projection.
  void registerProjections() override;

 private:
  const kinematics::RobotModel& model_;
  std::vector<double> weights_;
  double retraction_bias_ = 0.5;
  std::uint64_t sampler_seed_ = 0;
  mutable std::atomic<std::uint64_t> samplers_made_{0};
};

/// Draws configurations inside the telescoping limits (kinematics/sampling.hpp's scheme, with
/// OMPL's random number generator, so OMPL's seed makes runs repeatable). A share
/// (Options::retraction_bias) of the uniform draws puts the tubes from a random index k on flush
/// with tube k - 1 (k = 0: fully retracted), rotations still uniform: deployment states (turn
/// while retracted, then extend) that have measure zero in the joint box but are often the way
/// into a narrow airway. sampleUniformNear and
/// sampleGaussian perturb every coordinate (uniformly within the distance, or by a Gaussian
/// with that standard deviation, rotation coordinates scaled by 1/w_i) and project the result
/// into the limits.
class JointStateSampler : public ompl::base::StateSampler {
 public:
  explicit JointStateSampler(const JointStateSpace* space);
  void sampleUniform(ompl::base::State* state) override;
  void sampleUniformNear(ompl::base::State* state, const ompl::base::State* near,
                         double distance) override;
  void sampleGaussian(ompl::base::State* state, const ompl::base::State* mean,
                      double stdDev) override;

 private:
  const JointStateSpace* joints_;
};

/// The insertion-ordered deployment of `goal` from `from` (joint space, m and rad), as path
/// vertices to be joined by straight joint-space motions: `from`; `from`'s translations with
/// `goal`'s rotations (turn first: from a retracted start nothing is outside the base yet); then
/// one vertex per tube k, outermost first, with the distal ends e_j (= p_j + length_j, m from
/// the base) of tubes j <= k at their goal and those of the tubes inside it flush with tube k
/// (e_j = e_k of the goal for j > k), so the tubes extend in order, each carrying the tubes
/// inside it; the last vertex is `goal`. Vertices equal to the previous one are left out.
/// Precondition: `from` and `goal` satisfy the joint limits (throws cannula::Error naming which
/// otherwise); then so does every vertex and every straight motion between them (the limits are
/// linear inequalities).
std::vector<kinematics::Configuration> deploymentPath(const kinematics::RobotModel& model,
                                                      const kinematics::Configuration& from,
                                                      const kinematics::Configuration& goal);

/// A JointStateSampler whose uniform draws are, with probability `bias`, points on the
/// deployment paths (deploymentPath()) from `start` to the given goal configurations,
/// perturbed: a goal is picked uniformly, a point uniformly by joint-space length along its
/// path, then every coordinate gets a Gaussian of standard deviation `spread` (m in the
/// space's metric; rotation coordinates `spread` / w_i rad), projected into the limits. These
/// are the insertion-ordered motions "extend the tubes in order, turning on the way" along
/// which a robot enters a narrow airway; the other draws, sampleUniformNear and sampleGaussian
/// are JointStateSampler's. Without goals every draw is JointStateSampler's.
class DeploymentSampler : public JointStateSampler {
 public:
  /// Throws cannula::Error when bias is not in [0, 1], spread is negative or not finite, or a
  /// configuration breaks the joint limits. The space must outlive the sampler.
  DeploymentSampler(const JointStateSpace* space, const kinematics::Configuration& start,
                    const std::vector<kinematics::Configuration>& goals, double bias,
                    double spread);
  void sampleUniform(ompl::base::State* state) override;

 private:
  struct Path {
    std::vector<kinematics::Configuration> vertices;
    std::vector<double> cumulative;  ///< joint-space length up to each vertex (m)
  };
  std::vector<Path> paths_;
  double bias_, spread_;
};

}  // namespace cannula::planning
