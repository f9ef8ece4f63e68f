#include "cannula/kinematics/robot_model.hpp"

#include <cmath>
#include <sstream>

#include "cannula/constants.hpp"
#include "cannula/error.hpp"
#include "cannula/kinematics/limit_messages.hpp"
#include "numerics.hpp"

namespace cannula::kinematics {

namespace {

using detail::requirePositive;

constexpr double kLengthTolerance = 1e-12;  // m

std::string tubeLabel(std::size_t i, const TubeSpec& t) {
  std::ostringstream s;
  s << "tube " << i << " ('" << t.name << "')";
  return s.str();
}

}  // namespace

const char* toString(TorsionModel model) {
  switch (model) {
    case TorsionModel::Transmission:
      return "transmission";
    case TorsionModel::Rigid:
      return "rigid";
    case TorsionModel::Cosserat:
      return "cosserat";
  }
  return "unknown";
}

JointVector Configuration::toVector() const {
  JointVector q(2 * translation.size());
  for (Eigen::Index i = 0; i < translation.size(); ++i) {
    q[2 * i] = translation[i];
    q[2 * i + 1] = rotation[i];
  }
  return q;
}

Configuration Configuration::fromVector(const JointVector& q) {
  if (q.size() % 2 != 0 || q.size() > 2 * kMaxTubes) {
    std::ostringstream s;
    s << "joint vector: expected an even size of at most " << 2 * kMaxTubes << ", got " << q.size();
    throw Error(s.str());
  }
  Configuration c;
  const Eigen::Index n = q.size() / 2;
  c.translation.resize(n);
  c.rotation.resize(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    c.translation[i] = q[2 * i];
    c.rotation[i] = q[2 * i + 1];
  }
  return c;
}

RobotSpec RobotModel::spec() const {
  RobotSpec out;
  out.name = name_;
  out.torsion = torsion_;
  out.cosserat = cosserat_;
  out.tubes.reserve(tubes_.size());
  for (const Tube& t : tubes_) out.tubes.push_back(t.spec);
  return out;
}

RobotModel::RobotModel(RobotSpec spec)
    : name_(std::move(spec.name)), torsion_(spec.torsion), cosserat_(spec.cosserat) {
  if (torsion_ == TorsionModel::Cosserat) {
    if (!(cosserat_.steps_per_radian >= 1.0) || !std::isfinite(cosserat_.steps_per_radian)) {
      std::ostringstream s;
      s << "cosserat steps_per_radian: expected a finite number >= 1, got "
        << cosserat_.steps_per_radian;
      throw Error(s.str());
    }
    requirePositive(cosserat_.max_step, "cosserat max_step");
    requirePositive(cosserat_.curved_torsion_scale, "cosserat curved_torsion_scale");
  }
  if (spec.tubes.empty()) throw Error("robot tubes: expected at least one tube, got none");
  if (spec.tubes.size() > static_cast<std::size_t>(kMaxTubes)) {
    std::ostringstream s;
    s << "robot tubes: expected at most " << kMaxTubes << " tubes, got " << spec.tubes.size();
    throw Error(s.str());
  }
  tubes_.reserve(spec.tubes.size());
  for (std::size_t i = 0; i < spec.tubes.size(); ++i) {
    const TubeSpec& t = spec.tubes[i];
    const std::string label = tubeLabel(i, t);
    requirePositive(t.outer_diameter, label + " outer_diameter");
    if (!std::isfinite(t.inner_diameter) || t.inner_diameter < 0.0) {
      std::ostringstream s;
      s << label << " inner_diameter: expected a finite number >= 0, got " << t.inner_diameter;
      throw Error(s.str());
    }
    if (t.inner_diameter >= t.outer_diameter) {
      std::ostringstream s;
      s << label << " inner_diameter: expected less than outer_diameter (" << t.outer_diameter
        << " m), got " << t.inner_diameter << " m";
      throw Error(s.str());
    }
    requirePositive(t.youngs_modulus, label + " youngs_modulus");
    requirePositive(t.shear_modulus, label + " shear_modulus");
    if (t.sections.empty())
      throw Error(label + " sections: expected at least one section, got none");
    Tube tube;
    tube.spec = t;
    tube.boundaries.push_back(0.0);
    double straight_before_curve = 0.0;
    bool curved_seen = false;
    for (std::size_t k = 0; k < t.sections.size(); ++k) {
      const Section& sec = t.sections[k];
      requirePositive(sec.length, label + " sections[" + std::to_string(k) + "].length");
      if (!std::isfinite(sec.curvature)) {
        std::ostringstream s;
        s << label << " sections[" << k << "].curvature: expected a finite number, got "
          << sec.curvature;
        throw Error(s.str());
      }
      tube.length += sec.length;
      tube.boundaries.push_back(tube.length);
      if (sec.curvature != 0.0) curved_seen = true;
      if (!curved_seen) straight_before_curve += sec.length;
    }
    if (!(t.rotation_min <= t.rotation_max) || std::isnan(t.rotation_min) ||
        std::isnan(t.rotation_max)) {
      std::ostringstream s;
      s << label << " rotation limits: expected min <= max, got [" << t.rotation_min << ", "
        << t.rotation_max << "] rad";
      throw Error(s.str());
    }
    if (!(t.rotation_min <= 0.0 && t.rotation_max >= 0.0)) {
      // Every state is the one reached by turning the tubes from rest (all rotations 0): a range
      // without 0 leaves no state the model can reach.
      std::ostringstream s;
      s << label << " rotation limits: expected a range that contains 0 (the untwisted rest "
        << "every state is turned from), got [" << t.rotation_min << ", " << t.rotation_max
        << "] rad";
      throw Error(s.str());
    }
    if ((std::isfinite(t.rotation_min) && t.rotation_min < -kMaxRotation) ||
        (std::isfinite(t.rotation_max) && t.rotation_max > kMaxRotation)) {
      std::ostringstream s;
      s << label << " rotation limits: expected limits within the largest rotation the model "
        << "follows from rest, " << kMaxRotation << " rad in either sense, got [" << t.rotation_min
        << ", " << t.rotation_max << "] rad (leave a limit out for no limit of its own)";
      throw Error(s.str());
    }
    const double d4o = std::pow(t.outer_diameter, 4);
    const double d4i = std::pow(t.inner_diameter, 4);
    const double second_moment = kPi / 64.0 * (d4o - d4i);
    tube.bending_stiffness = t.youngs_modulus * second_moment;
    tube.torsional_stiffness = t.shear_modulus * 2.0 * second_moment;
    tube.transmission_length = t.transmission_length.value_or(straight_before_curve);
    tube.curved = curved_seen;
    tube.first_curve_offset = straight_before_curve;
    if (torsion_ == TorsionModel::Cosserat && curved_seen &&
        tube.transmission_length < straight_before_curve - kLengthTolerance) {
      std::ostringstream s;
      s << label << " transmission_length: expected at least the straight sections before the "
        << "first curve (" << straight_before_curve << " m) under the Cosserat model, got "
        << tube.transmission_length << " m";
      throw Error(s.str());
    }
    if (torsion_ == TorsionModel::Transmission || torsion_ == TorsionModel::Cosserat) {
      if (t.transmission_length) {
        requirePositive(*t.transmission_length, label + " transmission_length");
      } else if (curved_seen && tube.transmission_length <= 0.0) {
        throw Error(label +
                    " transmission_length: the tube is curved from its proximal end, so the "
                    "straight transmission has zero length; give transmission_length explicitly");
      }
      tube.transmission_stiffness =
          tube.transmission_length > 0.0
              ? tube.torsional_stiffness / tube.transmission_length
              : std::numeric_limits<double>::infinity();  // straight tube: torsion irrelevant
    } else {
      tube.transmission_stiffness = std::numeric_limits<double>::infinity();
    }
    if (i > 0) {
      const Tube& outer = tubes_.back();
      if (t.outer_diameter > outer.spec.inner_diameter) {
        std::ostringstream s;
        s << label << " outer_diameter: expected at most the inner diameter of tube " << i - 1
          << " ('" << outer.spec.name << "', " << outer.spec.inner_diameter << " m) so that it "
          << "nests, got " << t.outer_diameter << " m";
        throw Error(s.str());
      }
      if (tube.length < outer.length - kLengthTolerance) {
        std::ostringstream s;
        s << label << " length: expected at least the length of tube " << i - 1 << " ('"
          << outer.spec.name << "', " << outer.length << " m), since an inner tube never "
          << "retracts into its outer tube, got " << tube.length << " m";
        throw Error(s.str());
      }
    }
    tubes_.push_back(std::move(tube));
  }
  if (torsion_ == TorsionModel::Cosserat) {
    // Resolutions bounded above too: each step is stored for the sensitivities, and a step
    // far below anything the error needs (its 4th power falls with steps_per_radian) would
    // exhaust the memory. At most kMaxCosseratSteps steps over the longest tube from max_step,
    // and steps_per_radian at most kMaxStepsPerRadian (660 times the default).
    const double longest = tubes_.back().length;
    if (cosserat_.steps_per_radian > kMaxStepsPerRadian) {
      std::ostringstream s;
      s << "cosserat steps_per_radian: expected at most " << kMaxStepsPerRadian
        << " (the integration error falls as its 4th power; the default 15 keeps the tip within "
           "1 um), got "
        << cosserat_.steps_per_radian;
      throw Error(s.str());
    }
    if (cosserat_.max_step < longest / kMaxCosseratSteps) {
      std::ostringstream s;
      s << "cosserat max_step: expected at least " << longest / kMaxCosseratSteps << " m ("
        << kMaxCosseratSteps << " steps over the longest tube, " << longest << " m), got "
        << cosserat_.max_step << " m";
      throw Error(s.str());
    }
    cosserat_constants_ = cosseratConstantsOf();
  }
}

CosseratConstants RobotModel::cosseratConstantsOf() const {
  CosseratConstants st;
  st.tube_count = tubeCount();
  const double scale = cosserat_.curved_torsion_scale;
  for (int i = 0; i < st.tube_count; ++i) {
    const Tube& t = tube(i);
    st.free_index[static_cast<std::size_t>(i)] = -1;
    if (!t.curved) continue;
    CosseratTube& ft = st.free[static_cast<std::size_t>(st.free_count)];
    ft.tube = i;
    ft.bending_stiffness = t.bending_stiffness;
    ft.torsional_stiffness = t.torsional_stiffness;
    ft.curved_torsional_stiffness = scale * t.torsional_stiffness;
    ft.transmission_length = t.transmission_length;
    ft.transmission_stiffness = t.torsional_stiffness / t.transmission_length;
    ft.first_curve_offset = t.first_curve_offset;
    ft.length = t.length;
    ft.total_stiffness =
        1.0 / (ft.transmission_length / ft.torsional_stiffness +
               (ft.length - ft.first_curve_offset) / ft.curved_torsional_stiffness);
    st.free_index[static_cast<std::size_t>(i)] = st.free_count++;
  }
  return st;
}

void RobotModel::requireConfiguration(const Configuration& q, const char* what) const {
  const Eigen::Index n = tubeCount();
  if (q.translation.size() != n || q.rotation.size() != n) {
    std::ostringstream s;
    s << what << ": expected " << n << " translations and " << n << " rotations, got "
      << q.translation.size() << " and " << q.rotation.size();
    throw Error(s.str());
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!std::isfinite(q.translation[i]) || !std::isfinite(q.rotation[i])) {
      std::ostringstream s;
      s << what << ": expected finite values, got translation[" << i << "] = " << q.translation[i]
        << " m, rotation[" << i << "] = " << q.rotation[i] << " rad";
      throw Error(s.str());
    }
  }
}

LimitCheck RobotModel::checkLimits(const Configuration& q) const {
  return kinematics::checkLimits(*this, q, MessageUnits{});
}

LimitCheck checkLimits(const RobotModel& model, const Configuration& q, const MessageUnits& units) {
  model.requireConfiguration(q);
  if (!(units.metres_per_unit > 0.0) || !std::isfinite(units.metres_per_unit))
    throw Error("units.metres_per_unit: expected a positive length, got " +
                cannula::numberText(units.metres_per_unit));
  const int n = model.tubeCount();
  const std::vector<Tube>& tubes_ = model.tubes();
  auto fail = [](std::ostringstream& s) { return LimitCheck{false, s.str()}; };
  // Lengths and angles in the reader's units, tubes by number (0- or 1-based) and name.
  const double per_unit = units.metres_per_unit;
  const auto len = [&](double metres) {
    std::ostringstream s;
    s << metres / per_unit;
    return s.str();
  };
  const std::string lu = " " + units.length;
  const auto ang = [&](double radians) {
    std::ostringstream s;
    s << (units.degrees ? radians * 180.0 / kPi : radians);
    return s.str();
  };
  const std::string au = units.degrees ? " deg" : " rad";
  const int first = units.one_based_tubes ? 1 : 0;
  const auto tube = [&](int i) {
    return "tube " + std::to_string(i + first) + " ('" +
           tubes_[static_cast<std::size_t>(i)].spec.name + "')";
  };
  for (int i = 0; i < n; ++i) {
    const Tube& t = tubes_[static_cast<std::size_t>(i)];
    const double p = q.translation[i];
    if (p > kLengthTolerance) {
      std::ostringstream s;
      s << tube(i) << " translation " << len(p) << lu
        << ": its proximal end would be pushed past the base frame (expected <= 0" << lu << ")";
      return fail(s);
    }
    if (p < -t.length - kLengthTolerance) {
      // The value and the bound printed apart (numberText's 6 digits could show them equal).
      const auto [value, bound] = distinctNumberTexts(p, -t.length, 1.0 / per_unit);
      std::ostringstream s;
      s << tube(i) << " translation " << value << lu
        << ": its distal end would be behind the base frame (expected >= " << bound << lu << ")";
      return fail(s);
    }
    if (q.rotation[i] < t.spec.rotation_min || q.rotation[i] > t.spec.rotation_max) {
      const double to_unit = units.degrees ? 180.0 / kPi : 1.0;
      const bool below = q.rotation[i] < t.spec.rotation_min;
      const auto [value, bound] = distinctNumberTexts(
          q.rotation[i], below ? t.spec.rotation_min : t.spec.rotation_max, to_unit);
      std::ostringstream s;
      s << tube(i) << " rotation " << value << au << ": outside its limits ["
        << (below ? bound : ang(t.spec.rotation_min)) << ", "
        << (below ? ang(t.spec.rotation_max) : bound) << "]" << au;
      return fail(s);
    }
    if (std::abs(q.rotation[i]) > kMaxRotation) {
      std::ostringstream s;
      s << tube(i) << " rotation " << ang(q.rotation[i]) << au
        << ": beyond the largest rotation the model follows from rest, " << ang(kMaxRotation) << au
        << " in either sense (about 16,000 turns)";
      return fail(s);
    }
    if (i > 0) {
      const Tube& o = tubes_[static_cast<std::size_t>(i - 1)];
      if (p > q.translation[i - 1] + kLengthTolerance) {
        std::ostringstream s;
        s << tube(i) << " translation " << len(p) << lu << ": its carriage would be in front of "
          << tube(i - 1) << "'s (expected <= " << len(q.translation[i - 1]) << lu << ")";
        return fail(s);
      }
      const double end = p + t.length;
      const double outer_end = q.translation[i - 1] + o.length;
      if (end < outer_end - kLengthTolerance) {
        std::ostringstream s;
        s << tube(i) << " translation " << len(p) << lu << ": its distal end (s = " << len(end)
          << lu << ") would be inside " << tube(i - 1) << " (which ends at s = " << len(outer_end)
          << lu << ")";
        return fail(s);
      }
    }
  }
  return {};
}

Configuration RobotModel::configurationFromExtensions(const TubeVector& distal_ends) const {
  const int n = tubeCount();
  if (distal_ends.size() != n) {
    std::ostringstream s;
    s << "distal_ends: expected " << n << " entries, got " << distal_ends.size();
    throw Error(s.str());
  }
  Configuration q;
  q.translation.resize(n);
  q.rotation = TubeVector::Zero(n);
  for (int i = 0; i < n; ++i) q.translation[i] = distal_ends[i] - tubes_[i].length;
  const LimitCheck check = checkLimits(q);
  if (!check.ok) throw Error("distal_ends: " + check.message);
  return q;
}

Configuration RobotModel::midConfiguration() const {
  const int n = tubeCount();
  TubeVector ends(n);
  for (int i = 0; i < n; ++i)
    ends[i] = i == 0 ? 0.5 * tubes_[0].length
                     : ends[i - 1] + 0.5 * (tubes_[i].length - tubes_[i - 1].length);
  return configurationFromExtensions(ends);
}

}  // namespace cannula::kinematics
