#include "cannula/planning/state_space.hpp"

#include <ompl/base/spaces/RealVectorStateProjections.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "cannula/constants.hpp"
#include "cannula/error.hpp"
#include "cannula/kinematics/inverse_kinematics.hpp"

namespace cannula::planning {

namespace ob = ompl::base;
using kinematics::Configuration;

namespace {

/// Lateral offset of the end of a tube's curved part from its straight line (m): the sum over
/// its curved sections of (1 - cos(kappa l)) / kappa = 2 sin^2(kappa l / 2) / kappa.
double curvedOffset(const kinematics::Tube& tube) {
  double offset = 0.0;
  for (const kinematics::Section& s : tube.spec.sections) {
    const double k = std::abs(s.curvature);
    if (k == 0.0) continue;
    const double h = std::sin(0.5 * k * s.length);
    offset += 2.0 * h * h / k;
  }
  return offset;
}

}  // namespace

JointStateSpace::JointStateSpace(const kinematics::RobotModel& model)
    : JointStateSpace(model, Options{}) {}

JointStateSpace::JointStateSpace(const kinematics::RobotModel& model, const Options& options)
    : ob::RealVectorStateSpace(2 * static_cast<unsigned>(model.tubeCount())), model_(model) {
  if (!(options.default_rotation_range > 0.0) || !std::isfinite(options.default_rotation_range))
    throw Error("default_rotation_range: expected a positive finite angle");
  if (!(options.min_rotation_weight > 0.0) || !std::isfinite(options.min_rotation_weight))
    throw Error("min_rotation_weight: expected a positive finite length per radian");
  if (!(options.retraction_bias >= 0.0 && options.retraction_bias <= 1.0))
    throw Error("retraction_bias: expected a probability in [0, 1], got " +
                cannula::numberText(options.retraction_bias));
  retraction_bias_ = options.retraction_bias;
  setName("CannulaJoints" + getName());
  ob::RealVectorBounds bounds(getDimension());
  for (int i = 0; i < model.tubeCount(); ++i) {
    const kinematics::Tube& t = model.tube(i);
    bounds.setLow(2 * i, -t.length);
    bounds.setHigh(2 * i, 0.0);
    bounds.setLow(2 * i + 1, std::isfinite(t.spec.rotation_min) ? t.spec.rotation_min
                                                                : -options.default_rotation_range);
    bounds.setHigh(2 * i + 1, std::isfinite(t.spec.rotation_max) ? t.spec.rotation_max
                                                                 : options.default_rotation_range);
    if (!(bounds.low[2 * i + 1] < bounds.high[2 * i + 1]))
      throw Error("tube " + std::to_string(i) +
                  ": expected a rotation range, got an empty one (one-sided limits must lie "
                  "within default_rotation_range)");
    weights_.push_back(std::max(curvedOffset(t), options.min_rotation_weight));
    setDimensionName(2 * i, t.spec.name + ".translation");
    setDimensionName(2 * i + 1, t.spec.name + ".rotation");
  }
  setBounds(bounds);
}

Configuration JointStateSpace::toConfiguration(const ob::State* state) const {
  const double* v = state->as<StateType>()->values;
  const int n = model_.tubeCount();
  Configuration q;
  q.translation.resize(n);
  q.rotation.resize(n);
  for (int i = 0; i < n; ++i) {
    q.translation[i] = v[2 * i];
    q.rotation[i] = v[2 * i + 1];
  }
  return q;
}

void JointStateSpace::fromConfiguration(const Configuration& q, ob::State* state) const {
  const int n = model_.tubeCount();
  if (q.translation.size() != n || q.rotation.size() != n)
    throw Error("configuration: expected " + std::to_string(n) + " translations and rotations");
  double* v = state->as<StateType>()->values;
  for (int i = 0; i < n; ++i) {
    v[2 * i] = q.translation[i];
    v[2 * i + 1] = q.rotation[i];
  }
}

double JointStateSpace::distance(const ob::State* a, const ob::State* b) const {
  const double* x = a->as<StateType>()->values;
  const double* y = b->as<StateType>()->values;
  double sum = 0.0;
  for (std::size_t i = 0; i < weights_.size(); ++i) {
    const double dp = x[2 * i] - y[2 * i];
    const double da = weights_[i] * (x[2 * i + 1] - y[2 * i + 1]);
    sum += dp * dp + da * da;
  }
  return std::sqrt(sum);
}

double JointStateSpace::getMaximumExtent() const {
  double sum = 0.0;
  for (std::size_t i = 0; i < weights_.size(); ++i) {
    const double dp = bounds_.high[2 * i] - bounds_.low[2 * i];
    const double da = weights_[i] * (bounds_.high[2 * i + 1] - bounds_.low[2 * i + 1]);
    sum += dp * dp + da * da;
  }
  return std::sqrt(sum);
}

double JointStateSpace::getMeasure() const {
  // The weighted box (an upper bound of the telescoping polytope's measure).
  double m = 1.0;
  for (std::size_t i = 0; i < weights_.size(); ++i)
    m *= (bounds_.high[2 * i] - bounds_.low[2 * i]) * weights_[i] *
         (bounds_.high[2 * i + 1] - bounds_.low[2 * i + 1]);
  return m;
}

bool JointStateSpace::satisfiesBounds(const ob::State* state) const {
  if (!ob::RealVectorStateSpace::satisfiesBounds(state)) return false;
  const double* v = state->as<StateType>()->values;
  for (unsigned i = 0; i < getDimension(); ++i)
    if (!std::isfinite(v[i])) return false;
  return model_.checkLimits(toConfiguration(state)).ok;
}

void JointStateSpace::enforceBounds(ob::State* state) const {
  ob::RealVectorStateSpace::enforceBounds(state);
  fromConfiguration(kinematics::projectToLimits(model_, toConfiguration(state)), state);
}

void JointStateSpace::setSamplerSeed(std::uint64_t seed) {
  sampler_seed_ = seed;
  samplers_made_ = 0;
}

std::uint64_t JointStateSpace::nextSamplerSeed() const {
  if (sampler_seed_ == 0) return 0;
  // splitmix64 of (seed, k): distinct, well-mixed seeds per sampler.
  std::uint64_t z = sampler_seed_ + 0x9e3779b97f4a7c15ull * (samplers_made_.fetch_add(1) + 1);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

void JointStateSpace::registerProjections() {
  const unsigned n = getDimension();
  if (n <= 2) {
    ob::RealVectorStateSpace::registerProjections();
    return;
  }
  const unsigned p = std::max(2u, static_cast<unsigned>(std::ceil(std::log(double(n)))));
  // Gaussian entries (Box-Muller on a fixed-seed mt19937_64, its raw bits made uniform in
  // (0, 1], the same on every platform), rows made orthonormal (Gram-Schmidt), columns scaled by
  // 1 / the bounds' extent, as OMPL's ProjectionMatrix::ComputeRandom does.
  std::mt19937_64 rng(0x63616e6e756c61ull);
  const auto uniform = [&rng] { return (static_cast<double>(rng() >> 11) + 1.0) * 0x1p-53; };
  ob::ProjectionMatrix::Matrix m(p, n);
  for (unsigned r = 0; r < p; ++r)
    for (unsigned c = 0; c < n; ++c)
      m(r, c) = std::sqrt(-2.0 * std::log(uniform())) * std::cos(2.0 * kPi * uniform());
  for (unsigned r = 0; r < p; ++r) {
    for (unsigned k = 0; k < r; ++k) m.row(r) -= m.row(r).dot(m.row(k)) * m.row(k);
    m.row(r).normalize();
  }
  const std::vector<double> extent = getBounds().getDifference();
  for (unsigned c = 0; c < n; ++c)
    if (extent[c] > 0.0) m.col(c) /= extent[c];
  registerDefaultProjection(std::make_shared<ob::RealVectorLinearProjectionEvaluator>(this, m));
}

ob::StateSamplerPtr JointStateSpace::allocDefaultStateSampler() const {
  return std::make_shared<JointStateSampler>(this);
}

JointStateSampler::JointStateSampler(const JointStateSpace* space)
    : ob::StateSampler(space), joints_(space) {
  if (const std::uint64_t seed = space->nextSamplerSeed(); seed != 0)
    rng_.setLocalSeed(static_cast<std::uint_fast32_t>(seed | 1u));
}

void JointStateSampler::sampleUniform(ob::State* state) {
  // Distal ends outermost first, each uniform in what the limits leave given the previous one
  // (kinematics/sampling.hpp's scheme), rotations uniform within the bounds.
  const kinematics::RobotModel& model = joints_->model();
  const ob::RealVectorBounds& b = joints_->getBounds();
  double* v = state->as<JointStateSpace::StateType>()->values;
  // Retraction bias: with probability retraction_bias the tubes from a random index k on are
  // drawn flush with tube k - 1 (k = 0: fully retracted). These deployment states (turn the
  // tubes while retracted, then extend) have measure zero in the box, yet through narrow
  // airways they are often the way in.
  const int n = model.tubeCount();
  const int flush_from =
      rng_.uniform01() < joints_->retractionBias() ? rng_.uniformInt(0, n - 1) : n;
  double previous_end = 0.0, previous_length = 0.0;
  for (int i = 0; i < n; ++i) {
    const double length = model.tube(i).length;
    const double lo = previous_end;
    const double hi = i == 0 ? length : previous_end + (length - previous_length);
    const double end = i >= flush_from ? lo : std::min(rng_.uniformReal(lo, hi), hi);
    double p = std::min(0.0, end - length);
    if (i > 0) p = std::min(p, v[2 * (i - 1)]);
    v[2 * i] = p;
    v[2 * i + 1] = rng_.uniformReal(b.low[2 * i + 1], b.high[2 * i + 1]);
    previous_end = p + length;
    previous_length = length;
  }
}

void JointStateSampler::sampleUniformNear(ob::State* state, const ob::State* near,
                                          double distance) {
  const double* c = near->as<JointStateSpace::StateType>()->values;
  double* v = state->as<JointStateSpace::StateType>()->values;
  const std::vector<double>& w = joints_->rotationWeights();
  for (std::size_t i = 0; i < w.size(); ++i) {
    v[2 * i] = rng_.uniformReal(c[2 * i] - distance, c[2 * i] + distance);
    const double r = distance / w[i];
    v[2 * i + 1] = rng_.uniformReal(c[2 * i + 1] - r, c[2 * i + 1] + r);
  }
  joints_->enforceBounds(state);
}

void JointStateSampler::sampleGaussian(ob::State* state, const ob::State* mean, double stdDev) {
  const double* c = mean->as<JointStateSpace::StateType>()->values;
  double* v = state->as<JointStateSpace::StateType>()->values;
  const std::vector<double>& w = joints_->rotationWeights();
  for (std::size_t i = 0; i < w.size(); ++i) {
    v[2 * i] = rng_.gaussian(c[2 * i], stdDev);
    v[2 * i + 1] = rng_.gaussian(c[2 * i + 1], stdDev / w[i]);
  }
  joints_->enforceBounds(state);
}

// --- deployment ------------------------------------------------------------------------------

std::vector<Configuration> deploymentPath(const kinematics::RobotModel& model,
                                          const Configuration& from, const Configuration& goal) {
  model.requireConfiguration(from, "deployment start");
  model.requireConfiguration(goal, "deployment goal");
  for (const auto& [q, what] :
       {std::pair{&from, "deployment start"}, std::pair{&goal, "deployment goal"}})
    if (const kinematics::LimitCheck c = model.checkLimits(*q); !c.ok)
      throw Error(std::string(what) + ": expected a configuration inside the joint limits, " +
                  c.message);
  const int n = model.tubeCount();
  std::vector<Configuration> out{from};
  auto push = [&](const Configuration& q) {
    if (q.toVector() != out.back().toVector()) out.push_back(q);
  };
  Configuration turned = from;
  turned.rotation = goal.rotation;
  push(turned);
  for (int k = 0; k < n; ++k) {
    Configuration stage = goal;
    const double flush = goal.translation[k] + model.tube(k).length;  // e_k of the goal
    for (int j = k + 1; j < n; ++j) stage.translation[j] = flush - model.tube(j).length;
    push(stage);
  }
  return out;
}

DeploymentSampler::DeploymentSampler(const JointStateSpace* space, const Configuration& start,
                                     const std::vector<Configuration>& goals, double bias,
                                     double spread)
    : JointStateSampler(space), bias_(bias), spread_(spread) {
  if (!(bias >= 0.0 && bias <= 1.0))
    throw Error("deployment bias: expected a probability in [0, 1], got " +
                cannula::numberText(bias));
  if (!(spread >= 0.0) || !std::isfinite(spread))
    throw Error("deployment spread: expected a finite length >= 0, got " +
                cannula::numberText(spread));
  ob::State* a = space->allocState();
  ob::State* b = space->allocState();
  for (const Configuration& g : goals) {
    Path p;
    p.vertices = deploymentPath(space->model(), start, g);
    p.cumulative.push_back(0.0);
    for (std::size_t i = 1; i < p.vertices.size(); ++i) {
      space->fromConfiguration(p.vertices[i - 1], a);
      space->fromConfiguration(p.vertices[i], b);
      p.cumulative.push_back(p.cumulative.back() + space->distance(a, b));
    }
    paths_.push_back(std::move(p));
  }
  space->freeState(a);
  space->freeState(b);
}

void DeploymentSampler::sampleUniform(ob::State* state) {
  if (paths_.empty() || !(rng_.uniform01() < bias_)) {
    JointStateSampler::sampleUniform(state);
    return;
  }
  const JointStateSpace& space = *static_cast<const JointStateSpace*>(space_);
  const Path& p = paths_[static_cast<std::size_t>(rng_.uniformInt(0, int(paths_.size()) - 1))];
  Configuration q = p.vertices.back();
  if (p.vertices.size() > 1 && p.cumulative.back() > 0.0) {
    const double at = rng_.uniformReal(0.0, p.cumulative.back());
    std::size_t i = 1;
    while (i + 1 < p.vertices.size() && p.cumulative[i] < at) ++i;
    const double span = p.cumulative[i] - p.cumulative[i - 1];
    const double t = span > 0.0 ? (at - p.cumulative[i - 1]) / span : 1.0;
    q = Configuration::fromVector((1.0 - t) * p.vertices[i - 1].toVector() +
                                  t * p.vertices[i].toVector());
  }
  space.fromConfiguration(q, state);
  if (spread_ > 0.0) {
    double* v = state->as<JointStateSpace::StateType>()->values;
    const std::vector<double>& w = space.rotationWeights();
    for (std::size_t i = 0; i < w.size(); ++i) {
      v[2 * i] = rng_.gaussian(v[2 * i], spread_);
      v[2 * i + 1] = rng_.gaussian(v[2 * i + 1], spread_ / w[i]);
    }
  }
  space.enforceBounds(state);
}

}  // namespace cannula::planning
