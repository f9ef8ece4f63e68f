#include "cannula/kinematics/links.hpp"

#include <algorithm>

namespace cannula::kinematics {

namespace {

struct Transition {
  double s;
  int tube;
};

}  // namespace

std::size_t maxLinkCount(const RobotModel& model) {
  std::size_t count = 1;
  for (const Tube& t : model.tubes()) count += t.boundaries.size();
  return count;
}

void computeLinks(const RobotModel& model, const TubeVector& translation,
                  std::vector<Link>& links) {
  links.clear();
  const int n = model.tubeCount();
  // At most (sections + 1) points per tube plus the base: small, on the stack.
  std::array<Transition, 8 * kMaxTubes + 1> points_storage;
  std::size_t count = 0;
  std::vector<Transition> heap_points;  // only for robots with very many sections
  const bool use_heap = maxLinkCount(model) > points_storage.size();
  auto push = [&](Transition t) {
    if (use_heap) {
      heap_points.push_back(t);
    } else {
      points_storage[count++] = t;
    }
  };
  push({0.0, -1});
  for (int i = 0; i < n; ++i) {
    const Tube& tube = model.tube(i);
    const double p = translation[i];
    for (std::size_t k = 1; k < tube.boundaries.size(); ++k) {
      const double s = p + tube.boundaries[k];
      if (s > 0.0) push({s, i});
    }
  }
  Transition* first = use_heap ? heap_points.data() : points_storage.data();
  Transition* last = first + (use_heap ? heap_points.size() : count);
  std::sort(first, last, [](const Transition& a, const Transition& b) {
    return a.s < b.s || (a.s == b.s && a.tube < b.tube);
  });
  for (Transition* it = first; it + 1 < last; ++it) {
    Link link;
    link.s_begin = it->s;
    link.length = (it + 1)->s - it->s;
    link.begin_tube = it->tube;
    link.end_tube = (it + 1)->tube;
    // Evaluate each tube's section in the middle of the link. A zero-length link is the link
    // that opens when its end point moves past its begin point (the derivative jacobian.hpp
    // takes): a boundary of tube i exactly at its position counts as passed when it sorts no
    // later than the begin point (i <= begin_tube), as ahead otherwise.
    const double mid = it->s + 0.5 * link.length;
    for (int i = 0; i < n; ++i) {
      const Tube& tube = model.tube(i);
      const double local = mid - translation[i];
      if (local < 0.0) continue;
      std::size_t passed;  // section ends behind the link
      if (link.length > 0.0) {
        passed = static_cast<std::size_t>(
            std::upper_bound(tube.boundaries.begin() + 1, tube.boundaries.end(), local) -
            (tube.boundaries.begin() + 1));
      } else {
        passed = 0;
        for (std::size_t k = 1; k < tube.boundaries.size(); ++k) {
          const double b = tube.boundaries[k] + translation[i];
          if (b < it->s || (b == it->s && i <= it->tube)) ++passed;
        }
      }
      if (passed >= tube.spec.sections.size()) continue;  // beyond its distal end
      link.present |= (1u << i);
      link.stiffness_sum += tube.bending_stiffness;
      link.curvature[static_cast<std::size_t>(i)] = tube.spec.sections[passed].curvature;
    }
    if (link.present == 0) continue;  // cannot happen within the limits; defensive
    links.push_back(link);
  }
}

}  // namespace cannula::kinematics
