#include "cannula/kinematics/sampling.hpp"

#include <algorithm>
#include <cmath>

#include "cannula/error.hpp"

namespace cannula::kinematics {

Configuration randomConfiguration(const RobotModel& model, std::mt19937_64& rng,
                                  double rotation_half_range) {
  if (!(rotation_half_range >= 0.0))
    throw Error("rotation_half_range: expected a non-negative angle, got " +
                cannula::numberText(rotation_half_range));
  const int n = model.tubeCount();
  Configuration q;
  q.translation.resize(n);
  q.rotation.resize(n);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  double previous_end = 0.0;
  double previous_length = 0.0;
  for (int i = 0; i < n; ++i) {
    const Tube& t = model.tube(i);
    const double lo = previous_end;
    const double hi = i == 0 ? t.length : previous_end + (t.length - previous_length);
    const double end = std::min(lo + unit(rng) * (hi - lo), hi);
    q.translation[i] = std::min(0.0, end - t.length);
    if (i > 0) q.translation[i] = std::min(q.translation[i], q.translation[i - 1]);
    previous_end = q.translation[i] + t.length;
    previous_length = t.length;
    const double rlo = std::max(-rotation_half_range, t.spec.rotation_min);
    const double rhi = std::min(rotation_half_range, t.spec.rotation_max);
    if (!(rlo <= rhi))
      throw Error("rotation_half_range: tube " + std::to_string(i) +
                  "'s rotation limits leave no rotation within it");
    q.rotation[i] = rlo + unit(rng) * (rhi - rlo);
  }
  return q;
}

}  // namespace cannula::kinematics
