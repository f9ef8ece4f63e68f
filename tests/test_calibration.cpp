// Calibration: parameter estimates and their propagation, the bifurcation fit, the
// shape fit. Synthetic data with known answers; fixed seeds.

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>

#include "cannula/calibration/bifurcation_fit.hpp"
#include "cannula/calibration/parameters.hpp"
#include "cannula/calibration/shape_fit.hpp"
#include "cannula/error.hpp"
#include "cannula/io/robot_file.hpp"
#include "test_helpers.hpp"

namespace {

using namespace cannula;
using namespace cannula::calibration;
using cannula::test::kDeg;
using cannula::test::kPi;

// --- parameters ---------------------------------------------------------------------------------

TEST(Parameters, AnInvalidSpecIsRefusedNotTurnedIntoNumbers) {
  kinematics::RobotSpec spec = test::seedPrototypeSpec();
  EXPECT_TRUE(std::isfinite(physicalParameters(spec).x[0]));
  spec.tubes[0].youngs_modulus = std::nan("");
  EXPECT_THROW(physicalParameters(spec), Error);
  spec = test::seedPrototypeSpec();
  spec.tubes[0].outer_diameter = -1e-3;
  EXPECT_THROW(physicalParameters(spec), Error);
}

TEST(Parameters, AgreeWithTheModelFormulasAndTheBifurcationClosedForm) {
  const kinematics::RobotSpec spec = test::seedPrototypeSpec();
  const PhysicalParameters p = physicalParameters(spec);
  // docs/model.md section 6, written out independently with nu.
  const double nu = 0.35, E = 58e9;
  const double I1 = kPi / 64 * (std::pow(2.39e-3, 4) - std::pow(2.01e-3, 4));
  const double I2 = kPi / 64 * std::pow(1.60e-3, 4);
  const double k1 = E * I1, k2 = E * I2;
  const double L1 = 93.5e-3, L2 = 218.5e-3, kap1 = 9.9, kap2 = 13.8;
  const double b1 = k2 * L1 * kap1 * kap2 * (1 + nu) / (k1 + k2);
  const double b2 = k1 * L2 * (1 + nu) / (k2 * L1 * (1 + nu));
  EXPECT_NEAR(p.b1.nominal, b1, 1e-12 * b1);
  EXPECT_NEAR(p.b2.nominal, b2, 1e-12 * b2);
  EXPECT_NEAR(p.beta.nominal, -b1 * (1 + b2), 1e-12 * b1 * (1 + b2));
  EXPECT_NEAR(p.B.nominal, k1 / k2, 1e-12 * k1 / k2);
  // The kinematics core's closed form at full overlap: beta = -lambda / l.
  const kinematics::RobotModel model(spec);
  const kinematics::TwoTubeBifurcation bif =
      kinematics::twoTubeBifurcation(model, test::fullOverlap());
  EXPECT_NEAR(p.beta.nominal, bif.beta, 1e-9 * std::abs(bif.beta));
  EXPECT_NEAR(1.0 / std::abs(p.beta.nominal), bif.cessation_overlap, 1e-9);
  // No uncertainty given: everything exact.
  EXPECT_EQ(p.b1.sd, 0.0);
  EXPECT_EQ(p.beta.sd, 0.0);
}

TEST(Parameters, PropagationMatchesMonteCarloForSmallErrors) {
  const kinematics::RobotSpec spec = test::seedPrototypeSpec();
  std::vector<TubeUncertainty> u(2);
  for (TubeUncertainty& t : u) {
    t.outer_diameter = 0.5e-5;  // small: the first-order regime
    t.inner_diameter = 0.5e-5;
    t.youngs_modulus = 1e9;
    t.poisson_ratio = 0.01;
    t.transmission_length = 0.5e-3;
    t.curvature = 0.1;
  }
  const PhysicalParameters p = physicalParameters(spec, u);
  std::mt19937 rng(7);
  std::normal_distribution<double> z(0.0, 1.0);
  const int N = 20000;
  Eigen::Matrix<double, 4, Eigen::Dynamic> samples(4, N);
  for (int s = 0; s < N; ++s) {
    kinematics::RobotSpec x = spec;
    for (int i = 0; i < 2; ++i) {
      kinematics::TubeSpec& t = x.tubes[static_cast<std::size_t>(i)];
      const TubeUncertainty& ui = u[static_cast<std::size_t>(i)];
      const double nu = t.youngs_modulus / (2 * t.shear_modulus) - 1;
      t.outer_diameter += ui.outer_diameter * z(rng);
      if (t.inner_diameter > 0)
        t.inner_diameter += ui.inner_diameter * z(rng);
      else
        t.inner_diameter = std::abs(ui.inner_diameter * z(rng));  // ID^4: tiny either way
      t.youngs_modulus += ui.youngs_modulus * z(rng);
      t.shear_modulus = t.youngs_modulus / (2 * (1 + nu + ui.poisson_ratio * z(rng)));
      t.transmission_length =
          tubeShape(spec, i).transmission_length + ui.transmission_length * z(rng);
      t.sections[1].curvature += ui.curvature * z(rng);
    }
    const PhysicalParameters q = physicalParameters(x);
    samples.col(s) << q.b1.nominal, q.b2.nominal, q.beta.nominal, q.B.nominal;
  }
  const Eigen::Vector4d mean = samples.rowwise().mean();
  const Eigen::Vector4d sd =
      ((samples.colwise() - mean).cwiseAbs2().rowwise().sum() / (N - 1)).cwiseSqrt();
  const Eigen::Vector4d propagated(p.b1.sd, p.b2.sd, p.beta.sd, p.B.sd);
  for (int k = 0; k < 4; ++k) {
    EXPECT_GT(propagated[k], 0.0);
    EXPECT_NEAR(sd[k] / propagated[k], 1.0, 0.04) << "parameter " << k;
  }
}

TEST(Parameters, SpecWithParametersRealisesThem) {
  const kinematics::RobotSpec spec = test::seedPrototypeSpec();
  const kinematics::RobotSpec s = specWithParameters(spec, 3.0, 0.7, 2.5);
  const PhysicalParameters p = physicalParameters(s);
  EXPECT_NEAR(p.b1.nominal, 3.0, 1e-12);
  EXPECT_NEAR(p.b2.nominal, 0.7, 1e-12);
  EXPECT_NEAR(p.B.nominal, 2.5, 1e-12);
  EXPECT_THROW(specWithParameters(spec, -3.0, 0.7, 2.5), Error);
  EXPECT_THROW(specWithParameters(spec, 3.0, 0.0, 2.5), Error);
  EXPECT_THROW(physicalParameters(spec, {}, 1, 0), Error);
  EXPECT_THROW(physicalParameters(spec, std::vector<TubeUncertainty>(1)), Error);
}

TEST(Parameters, RobotFileTolerances) {
  const std::string yaml = R"(name: t
length_unit: mm
torsion: transmission
tubes:
  - name: tube
    outer_diameter: 2.39
    inner_diameter: 2.01
    youngs_modulus: 58.0e9
    poisson_ratio: 0.35
    tolerances: {outer_diameter: 0.0254, youngs_modulus: 17.0e9, poisson_ratio: 0.125,
                 transmission_length: 1.0, curvature: 0.00099}
    sections:
      - {length: 93.5, curvature: 0.0}
      - {length: 92.3, curvature: 0.0099}
  - name: wire
    outer_diameter: 1.60
    inner_diameter: 0.0
    youngs_modulus: 58.0e9
    shear_modulus: 21.0e9
    tolerances: {shear_modulus: 2.0e9}
    sections:
      - {length: 218.5, curvature: 0.0}
      - {length: 85.0, curvature: 0.0138}
)";
  const std::vector<io::TubeTolerances> t = io::parseRobotTolerances(yaml);
  ASSERT_EQ(t.size(), 2u);
  EXPECT_DOUBLE_EQ(t[0].outer_diameter, 0.0254e-3);
  EXPECT_DOUBLE_EQ(t[0].inner_diameter, 0.0);
  EXPECT_DOUBLE_EQ(t[0].youngs_modulus, 17e9);
  EXPECT_DOUBLE_EQ(t[0].transmission_length, 1e-3);
  EXPECT_DOUBLE_EQ(t[0].curvature, 0.99);
  EXPECT_TRUE(t[0].poisson_ratio_given);
  EXPECT_FALSE(t[1].poisson_ratio_given);
  EXPECT_DOUBLE_EQ(t[1].shear_modulus, 2e9);
  // The spec is unchanged by the tolerances.
  EXPECT_NO_THROW(io::parseRobotSpec(yaml));
  std::string bad = yaml;
  bad.replace(bad.find("shear_modulus: 2.0e9"), 20, "poisson_ratio: 0.1");
  try {
    io::parseRobotTolerances(bad, "r.yaml");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("tubes[1].tolerances.poisson_ratio"), std::string::npos)
        << e.what();
  }
  bad = yaml;
  bad.replace(bad.find("curvature: 0.00099"), 18, "curvature: -1");
  EXPECT_THROW(io::parseRobotTolerances(bad), Error);
  bad = yaml;
  bad.replace(bad.find("curvature: 0.00099"), 18, "curv: 1");
  EXPECT_THROW(io::parseRobotSpec(bad), Error);
}

// --- bifurcation ------------------------------------------------------------------------------

std::vector<SnapMeasurement> snapData(double beta, double noise_rad, unsigned seed, int n = 12) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> z(0.0, 1.0);
  std::vector<SnapMeasurement> d;
  const double l0 = 1.0 / std::abs(beta);
  for (int k = 0; k < n; ++k) {
    const double l = l0 * (1.6 + 1.9 * k / (n - 1));
    d.push_back({l, snapRotationModel(beta, l) + noise_rad * z(rng)});
  }
  return d;
}

TEST(Bifurcation, ClosedFormAndInverse) {
  EXPECT_DOUBLE_EQ(snapRotationModel(-10.0, 0.05), kPi);  // lambda = 0.5
  const double lambda = 2.5;
  const auto ref = kinematics::snapRelativeRotation(lambda);
  ASSERT_TRUE(ref.has_value());
  EXPECT_NEAR(snapRotationModel(-25.0, 0.1), *ref, 1e-14);
  EXPECT_NEAR(lambdaForSnapRotation(*ref), lambda, 1e-12);
  EXPECT_THROW(lambdaForSnapRotation(kPi), Error);
}

TEST(Bifurcation, NoiseFreeDataGiveBetaExactly) {
  const double beta = physicalParameters(test::seedPrototypeSpec()).beta.nominal;
  const BifurcationFit f = fitBifurcation(snapData(beta, 0.0, 1));
  ASSERT_EQ(f.status, FitStatus::Ok) << f.message;
  EXPECT_NEAR(f.beta, beta, 1e-10 * std::abs(beta));
  EXPECT_LT(f.beta_se, 1e-8);
  EXPECT_TRUE(f.no_snap.empty());
  EXPECT_NEAR(f.cessation_overlap, 1.0 / std::abs(beta), 1e-9);
}

TEST(Bifurcation, NoisyDataGiveBetaWithinItsInterval) {
  const double beta = physicalParameters(test::seedPrototypeSpec()).beta.nominal;
  // Coverage over many synthetic data sets: about 95 % of the intervals hold the true beta.
  int covered = 0;
  const int sets = 200;
  for (int k = 0; k < sets; ++k) {
    const BifurcationFit f = fitBifurcation(snapData(beta, 3 * kDeg, 100 + k));
    ASSERT_EQ(f.status, FitStatus::Ok) << f.message;
    EXPECT_LT(f.ci_low, f.beta);
    EXPECT_GT(f.ci_high, f.beta);
    covered += f.ci_low <= beta && beta <= f.ci_high;
    if (k == 0) {
      std::printf("beta %.6g (true %.6g), se %.3g, ci [%.6g, %.6g]\n", f.beta, beta, f.beta_se,
                  f.ci_low, f.ci_high);
    }
  }
  std::printf("coverage %d of %d\n", covered, sets);
  EXPECT_GE(covered, 180);
  EXPECT_LE(covered, 200);
  const BifurcationFit f = fitBifurcation(snapData(beta, 3 * kDeg, 3));
  EXPECT_LE(f.ci_low, beta);
  EXPECT_GE(f.ci_high, beta);
  EXPECT_LT(f.beta_se, 0.05 * std::abs(beta));
}

TEST(Bifurcation, MeasurementsWhereNoSnapCanOccurAreReported) {
  const double beta = -20.0;  // cessation overlap 50 mm
  std::vector<SnapMeasurement> d = snapData(beta, 0.0, 1);
  d.push_back({0.04, 200 * kDeg});  // below the cessation overlap: inconsistent with beta
  const BifurcationFit f = fitBifurcation(d);
  ASSERT_EQ(f.status, FitStatus::Ok) << f.message;
  ASSERT_EQ(f.no_snap.size(), 1u);
  EXPECT_EQ(f.no_snap[0], static_cast<int>(d.size()) - 1);
  EXPECT_NEAR(f.residuals.back(), 20 * kDeg, 1e-9);
}

/// The prediction residual of measurement k by the fit of the others, over its standard error
/// (the scatter of the others and the prediction's own uncertainty): the externally studentized
/// residual computed by refitting, which the fit's linearised formula must reproduce.
double leaveOneOutStudentized(const std::vector<SnapMeasurement>& d, std::size_t k) {
  std::vector<SnapMeasurement> others = d;
  others.erase(others.begin() + static_cast<long>(k));
  const BifurcationFit f = fitBifurcation(others);
  double ssr = 0.0, jtj = 0.0;
  const auto slope = [](double beta, double l) {  // dD*/dbeta, by the closed form's derivative
    const double lambda = -beta * l;
    return lambda > 1.0 ? l * std::sqrt(lambda * lambda - 1.0) / lambda : 0.0;
  };
  for (const SnapMeasurement& m : others) {
    const double r = m.relative_rotation - snapRotationModel(f.beta, m.overlap);
    ssr += r * r;
    jtj += std::pow(slope(f.beta, m.overlap), 2);
  }
  const double s = std::sqrt(ssr / static_cast<double>(others.size() - 1));
  const double e = d[k].relative_rotation - snapRotationModel(f.beta, d[k].overlap);
  return e / (s * std::sqrt(1.0 + std::pow(slope(f.beta, d[k].overlap), 2) / jtj));
}

TEST(Bifurcation, StudentizedResidualsAgreeWithRefittingWithoutEachMeasurement) {
  const double beta = physicalParameters(test::seedPrototypeSpec()).beta.nominal;
  const std::vector<SnapMeasurement> d = snapData(beta, 2 * kDeg, 7);
  const BifurcationFit f = fitBifurcation(d);
  ASSERT_EQ(f.status, FitStatus::Ok) << f.message;
  ASSERT_EQ(f.studentized_residuals.size(), d.size());
  for (std::size_t k = 0; k < d.size(); ++k) {
    const double loo = leaveOneOutStudentized(d, k);
    EXPECT_NEAR(f.studentized_residuals[k], loo, 0.02 * std::abs(loo) + 1e-3)
        << "measurement " << k;
  }
  // Bonferroni: the t quantile 1 - 0.05 / 24 at 10 degrees of freedom (3.6915, by integrating
  // the density numerically).
  EXPECT_NEAR(f.outlier_threshold, 3.6915, 1e-3);
}

TEST(Bifurcation, ATypingSlipIsAnOutlierAndCleanDataRarelyHaveOne) {
  const double beta = physicalParameters(test::seedPrototypeSpec()).beta.nominal;
  std::vector<SnapMeasurement> d = snapData(beta, 2 * kDeg, 3);
  // 237 written as 2370: the relative rotation ten times too large in degrees... in a range the
  // closed form can reach, so the fit is not refused, only pulled.
  const std::size_t slip = 5;
  d[slip].relative_rotation = 10.0 * std::round(d[slip].relative_rotation / kDeg) * kDeg;
  const BifurcationFit f = fitBifurcation(d);
  ASSERT_EQ(f.outliers.size(), 1u) << f.beta;
  EXPECT_EQ(f.outliers[0], static_cast<int>(slip));
  bool named = false;
  for (const FitWarning& w : f.warnings) {
    if (w.measurement == static_cast<int>(slip) &&
        w.message.find("an outlier") != std::string::npos)
      named = true;
  }
  EXPECT_TRUE(named);
  // Its value is also above two turns: the implausible-value warning names it too.
  ASSERT_GT(d[slip].relative_rotation, 4 * kPi);
  EXPECT_TRUE(std::any_of(f.warnings.begin(), f.warnings.end(), [&](const FitWarning& w) {
    return w.measurement == static_cast<int>(slip) &&
           w.message.find("more than two turns") != std::string::npos;
  }));
  // Without the slip the same data set has none; over many clean sets the test flags at most
  // about its 5 % family-wise rate (binomial, 200 sets: mean <= 10, sd 3).
  int flagged = 0;
  for (unsigned seed = 0; seed < 200; ++seed) {
    flagged += !fitBifurcation(snapData(beta, 2 * kDeg, 1000 + seed)).outliers.empty();
  }
  EXPECT_LE(flagged, 22);
  EXPECT_TRUE(fitBifurcation(snapData(beta, 2 * kDeg, 3)).outliers.empty());
}

TEST(Bifurcation, ImplausibleValuesAndDataWithoutScatterAreWarnedOf) {
  const double beta = physicalParameters(test::seedPrototypeSpec()).beta.nominal;
  const auto count = [](const BifurcationFit& f, const std::string& text) {
    int c = 0;
    for (const FitWarning& w : f.warnings) c += w.message.find(text) != std::string::npos;
    return c;
  };
  // Noisy data in plausible units: no warning at all.
  const BifurcationFit clean = fitBifurcation(snapData(beta, 2 * kDeg, 3));
  EXPECT_TRUE(clean.warnings.empty()) << clean.warnings.front().message;
  // Overlaps in metres written where millimetres are read: every one below 1 mm.
  std::vector<SnapMeasurement> d = snapData(beta, 2 * kDeg, 3);
  for (SnapMeasurement& m : d) m.overlap *= 1e-3;
  const BifurcationFit metres = fitBifurcation(d);
  EXPECT_EQ(count(metres, "below 1 mm"), static_cast<int>(d.size()));
  EXPECT_EQ(metres.warnings.front().measurement, 0);
  // Three identical rows: an exact fit at one overlap, an interval of no width from the data.
  const double l = 2.0 / std::abs(beta);
  const BifurcationFit same = fitBifurcation({{l, snapRotationModel(beta, l) + 0.1},
                                              {l, snapRotationModel(beta, l) + 0.1},
                                              {l, snapRotationModel(beta, l) + 0.1}});
  EXPECT_EQ(same.status, FitStatus::Ok) << same.message;
  EXPECT_EQ(count(same, "residuals are all below"), 1);
  EXPECT_EQ(count(same, "every measurement has the same overlap"), 1);
  // ... and the second and third rows repeat the first.
  EXPECT_EQ(count(same, "repeats an earlier measurement"), 2);
  for (const FitWarning& w : same.warnings)
    EXPECT_EQ(w.measurement,
              w.message.find("repeats") != std::string::npos ? (w.measurement == 1 ? 1 : 2) : -1)
        << w.message;
  // A noisy data set with one row copied: that copy alone is named (the fit counts it twice).
  std::vector<SnapMeasurement> copied = snapData(beta, 2 * kDeg, 3);
  copied.insert(copied.begin() + 4, copied[1]);
  const BifurcationFit twice = fitBifurcation(copied);
  ASSERT_EQ(count(twice, "repeats an earlier measurement"), 1);
  for (const FitWarning& w : twice.warnings)
    if (w.message.find("repeats") != std::string::npos) EXPECT_EQ(w.measurement, 4);
  // Two rows repeated and a third a degree off: the third cannot be tested against others that
  // agree exactly (it was "3e7 times their scatter"); the repeated ones are tested against it.
  const BifurcationFit repeated =
      fitBifurcation({{l, snapRotationModel(beta, l)},
                      {l, snapRotationModel(beta, l)},
                      {1.5 * l, snapRotationModel(beta, 1.5 * l) + kDeg}});
  EXPECT_TRUE(repeated.outliers.empty()) << repeated.studentized_residuals[2];
  EXPECT_TRUE(std::isnan(repeated.studentized_residuals[2]));
  EXPECT_TRUE(std::isfinite(repeated.studentized_residuals[0]));
  EXPECT_THROW(fitBifurcation(snapData(beta, 0.0, 1), BifurcationFitOptions{0.95, 200, 1e-13, 0.0}),
               Error);
}

TEST(Bifurcation, BadDataAreRefused) {
  EXPECT_THROW(fitBifurcation({{0.1, 4.0}}), Error);  // too few
  EXPECT_THROW(fitBifurcation({{0.1, 4.0}, {0.2, std::nan("")}}), Error);
  EXPECT_THROW(fitBifurcation({{0.1, 4.0}, {0.2, 170 * kDeg}}), Error);  // no snap below 180
  EXPECT_THROW(fitBifurcation({{0.1, 4.0}, {-0.2, 5.0}}), Error);
  try {
    fitBifurcation({{0.1, 4.0}, {0.2, 3.0}});
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("measurement 1"), std::string::npos) << e.what();
  }
  // One measurement far from the others: at the fitted beta it alone can snap.
  const BifurcationFit f =
      fitBifurcation({{0.2, 182 * kDeg}, {0.01, 181 * kDeg}, {0.011, 181 * kDeg}});
  EXPECT_EQ(f.status, FitStatus::IllConditioned) << f.beta;
  EXPECT_FALSE(f.message.empty());
}

// --- shape --------------------------------------------------------------------------------------

std::vector<ShapeMeasurement> shapeData(const kinematics::RobotModel& truth, const BaseFrame& frame,
                                        double noise, unsigned seed) {
  std::vector<ShapeMeasurement> d;
  const double ends[][2] = {{100, 110}, {140, 180}, {150, 200}, {170, 220}, {180, 190}, {120, 205}};
  const double rot[][2] = {{0, 0}, {0, 60}, {30, 150}, {-40, 120}, {90, -30}, {10, 200}};
  for (int c = 0; c < 6; ++c) {
    for (int r = 0; r < 2; ++r) {
      kinematics::TubeVector e(2);
      e << ends[c][0] * 1e-3, ends[c][1] * 1e-3;
      kinematics::Configuration q = truth.configurationFromExtensions(e);
      q.rotation << rot[(c + 3 * r) % 6][0] * kDeg, rot[(c + 3 * r) % 6][1] * kDeg;
      ShapeMeasurement m;
      m.q = q;
      m.kind = PointKind::Tip;
      d.push_back(m);
      m.kind = PointKind::OuterEnd;
      d.push_back(m);
      m.kind = PointKind::Fiducial;
      m.arc_length = 0.02;
      d.push_back(m);
    }
  }
  const std::vector<Eigen::Vector3d> p = predictPoints(truth, d, frame);
  std::mt19937 rng(seed);
  std::normal_distribution<double> z(0.0, noise);
  for (std::size_t k = 0; k < d.size(); ++k) {
    d[k].measured = p[k] + Eigen::Vector3d(z(rng), z(rng), z(rng));
  }
  return d;
}

BaseFrame trueFrame() {
  BaseFrame f;
  f.position = Eigen::Vector3d(0.05, -0.02, 0.3);
  f.rotation = Eigen::Vector3d(0.3, -0.2, 1.0);
  return f;
}

TEST(Shape, RegistrationRecoversAKnownFrame) {
  const BaseFrame f = trueFrame();
  const std::vector<Eigen::Vector3d> base = {
      {0, 0, 0}, {0.03, 0, 0}, {0, 0.02, 0}, {0.01, 0.01, 0.01}};
  std::vector<Eigen::Vector3d> world;
  for (const auto& b : base) world.push_back(f.pose() * b);
  const BaseFrame g = registerBaseFrame(base, world);
  EXPECT_TRUE(test::near(g.position, f.position, 1e-12));
  EXPECT_TRUE(test::near(g.rotation, f.rotation, 1e-12));
  EXPECT_THROW(
      registerBaseFrame({{0, 0, 0}, {1, 0, 0}, {2, 0, 0}}, {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}}),
      Error);
  EXPECT_THROW(registerBaseFrame({{0, 0, 0}, {1, 0, 0}}, {{0, 0, 0}, {1, 0, 0}}), Error);
}

TEST(Shape, MirroredRegistrationPointsAreRefused) {
  const BaseFrame f = trueFrame();
  const std::vector<Eigen::Vector3d> base = {
      {0, 0, 0}, {0.03, 0, 0}, {0, 0.02, 0}, {0.01, 0.01, 0.01}};
  std::vector<Eigen::Vector3d> mirrored;  // the world points of base with z flipped
  for (const auto& b : base) mirrored.push_back(f.pose() * Eigen::Vector3d(b.x(), b.y(), -b.z()));
  try {
    registerBaseFrame(base, mirrored);
    ADD_FAILURE() << "a mirrored point set was registered";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("mirror image"), std::string::npos) << e.what();
  }
  // Points in a plane: the mirror image of a planar set is a rotation of it (turned over), so
  // such a set registers as given.
  const std::vector<Eigen::Vector3d> planar = {
      {0, 0, 0}, {0.03, 0, 0}, {0, 0.02, 0}, {0.01, 0.01, 0}};
  std::vector<Eigen::Vector3d> flipped;
  for (const auto& b : planar) flipped.push_back(f.pose() * Eigen::Vector3d(-b.x(), b.y(), b.z()));
  const BaseFrame g = registerBaseFrame(planar, flipped);
  for (std::size_t k = 0; k < planar.size(); ++k)
    EXPECT_TRUE(test::near(g.pose() * planar[k], flipped[k], 1e-12));
  // Collinear base points: the message says how far off a line they are, in mm.
  try {
    registerBaseFrame({{0, 0, 0}, {0.01, 0, 0}, {0.02, 0, 0}},
                      {{0, 0, 0}, {0.01, 0, 0}, {0.02, 0, 0}});
    ADD_FAILURE() << "collinear points were registered";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("0 mm (rms) off their best line"), std::string::npos)
        << e.what();
  }
}

TEST(Shape, ParametersStayWithinAFactorOfTheirNominalValues) {
  // The robot has three times the nominal b1; a fit bounded to a factor 1.5 stops at the bound
  // and says so, one with the default bound (100) finds it.
  const kinematics::RobotSpec nominal = test::seedPrototypeSpec();
  const PhysicalParameters p = physicalParameters(nominal);
  const double b1 = 3.0 * p.b1.nominal;
  const kinematics::RobotModel truth(specWithParameters(nominal, b1, p.b2.nominal, p.B.nominal));
  const std::vector<ShapeMeasurement> d = shapeData(truth, trueFrame(), 0.0, 1);
  ShapeFitOptions o;
  o.parameter_factor = 1.5;
  const ShapeFitResult bounded =
      fitShape(nominal, kinematics::TorsionModel::Transmission, d, trueFrame(), o);
  EXPECT_TRUE(bounded.parameters_at_bound);
  EXPECT_EQ(bounded.status, FitStatus::NotConverged);
  EXPECT_NE(bounded.message.find("bound"), std::string::npos) << bounded.message;
  EXPECT_NEAR(bounded.fitted_parameters[0] / p.b1.nominal, 1.5, 1e-9);
  EXPECT_FALSE(bounded.intervals_valid);
  const ShapeFitResult free =
      fitShape(nominal, kinematics::TorsionModel::Transmission, d, trueFrame());
  EXPECT_FALSE(free.parameters_at_bound);
  ASSERT_EQ(free.status, FitStatus::Ok) << free.message;
  EXPECT_NEAR(free.fitted_parameters[0], b1, 0.05 * std::abs(b1));
  for (double bad : {1.0, 0.5, std::numeric_limits<double>::infinity()}) {
    o.parameter_factor = bad;
    EXPECT_THROW(fitShape(nominal, kinematics::TorsionModel::Transmission, d, trueFrame(), o),
                 Error);
  }
}

TEST(Shape, NoiseFreeDataGiveTheParametersExactly) {
  const kinematics::RobotSpec nominal = test::seedPrototypeSpec();
  const PhysicalParameters p = physicalParameters(nominal);
  const double b1 = 1.3 * p.b1.nominal, b2 = 0.8 * p.b2.nominal;
  const kinematics::RobotModel truth(specWithParameters(nominal, b1, b2, p.B.nominal));
  const std::vector<ShapeMeasurement> d = shapeData(truth, trueFrame(), 0.0, 1);
  BaseFrame start = trueFrame();
  start.position += Eigen::Vector3d(0.003, -0.002, 0.004);
  start.rotation += Eigen::Vector3d(0.05, 0.03, -0.04);
  const ShapeFitResult r = fitShape(nominal, kinematics::TorsionModel::Transmission, d, start);
  ASSERT_EQ(r.status, FitStatus::Ok) << r.message;
  ASSERT_EQ(r.fitted_parameters.size(), 2u);
  std::printf("noise-free: b1 %.9g (true %.9g), b2 %.9g (true %.9g), max error %.3g m\n",
              r.fitted_parameters[0], b1, r.fitted_parameters[1], b2, r.max_error_after);
  EXPECT_NEAR(r.fitted_parameters[0], b1, 1e-6 * b1);
  EXPECT_NEAR(r.fitted_parameters[1], b2, 1e-6 * b2);
  EXPECT_TRUE(test::near(r.fitted_frame.position, trueFrame().position, 1e-8));
  EXPECT_TRUE(test::near(r.fitted_frame.rotation, trueFrame().rotation, 1e-7));
  EXPECT_LT(r.max_tip_error_after, 1e-8);
  EXPECT_GT(r.mean_tip_error_before, 1e-3);
  // No noise: the standard errors vanish (to rounding) and the intervals collapse on the values.
  EXPECT_TRUE(r.intervals_valid);
  EXPECT_EQ(r.degrees_of_freedom, 3 * static_cast<int>(d.size()) - 8);
  ASSERT_EQ(r.standard_errors.size(), 2u);
  ASSERT_EQ(r.ci95.size(), 2u);
  ASSERT_EQ(r.coordinate_standard_errors.size(), 8u);
  std::printf("noise-free: se b1 %.3g, b2 %.3g, residual sd %.3g m\n", r.standard_errors[0],
              r.standard_errors[1], r.residual_sd);
  EXPECT_LT(r.residual_sd, 1e-10);
  for (int j = 0; j < 2; ++j) {
    const double v = r.fitted_parameters[j];
    EXPECT_LT(r.standard_errors[j], 1e-8 * v) << j;
    EXPECT_NEAR(r.ci95[j][0], v, 1e-7 * v) << j;
    EXPECT_NEAR(r.ci95[j][1], v, 1e-7 * v) << j;
  }
  for (double se : r.coordinate_standard_errors) EXPECT_LT(se, 1e-8);
}

TEST(Shape, ConfidenceIntervalsCoverTheTrueValues) {
  // Repeated synthetic data sets (known parameters, Gaussian noise of 0.2 mm per coordinate,
  // different seeds): the 95 % intervals must contain the true b1 and b2 in about 95 % of the
  // sets. The covariance is the least-squares one while the objective is the sum of distances
  // (shape_fit.hpp): about 93 % expected; at least 80 % of 40 sets required.
  const kinematics::RobotSpec nominal = test::seedPrototypeSpec();
  const PhysicalParameters p = physicalParameters(nominal);
  const double b1 = 1.3 * p.b1.nominal, b2 = 0.8 * p.b2.nominal;
  const kinematics::RobotModel truth(specWithParameters(nominal, b1, b2, p.B.nominal));
  const BaseFrame f = trueFrame();
  const Eigen::Matrix<double, 6, 1> frame_true =
      (Eigen::Matrix<double, 6, 1>() << f.position, f.rotation).finished();
  const int sets = 40;
  ShapeFitOptions o;
  o.max_iterations = 2000;  // reweighted Gauss-Newton converges linearly, on some sets slowly
  o.tolerance = 1e-10;      // far below the spread of the estimates
  int cover_b1 = 0, cover_b2 = 0, cover_frame = 0, frame_total = 0, max_iterations = 0;
  double sum1 = 0.0, sum1sq = 0.0, sum2 = 0.0, sum2sq = 0.0, se1 = 0.0, se2 = 0.0;
  for (int k = 0; k < sets; ++k) {
    const std::vector<ShapeMeasurement> d = shapeData(truth, f, 0.2e-3, 100 + k);
    const ShapeFitResult r = fitShape(nominal, kinematics::TorsionModel::Transmission, d, f, o);
    ASSERT_EQ(r.status, FitStatus::Ok) << k << ": " << r.message;
    max_iterations = std::max(max_iterations, r.iterations);
    ASSERT_TRUE(r.intervals_valid) << k;
    ASSERT_EQ(r.ci95.size(), 2u);
    const double v1 = r.fitted_parameters[0], v2 = r.fitted_parameters[1];
    EXPECT_LT(r.ci95[0][0], v1);
    EXPECT_GT(r.ci95[0][1], v1);
    // Delta method: se(b) = b se(log b).
    EXPECT_NEAR(r.standard_errors[0], v1 * r.coordinate_standard_errors[0], 1e-12 * v1);
    cover_b1 += r.ci95[0][0] <= b1 && b1 <= r.ci95[0][1];
    cover_b2 += r.ci95[1][0] <= b2 && b2 <= r.ci95[1][1];
    for (int i = 0; i < 6; ++i) {
      const std::array<double, 2>& ci = r.coordinate_ci95[2 + i];
      cover_frame += ci[0] <= frame_true[i] && frame_true[i] <= ci[1];
      ++frame_total;
    }
    sum1 += v1;
    sum1sq += v1 * v1;
    sum2 += v2;
    sum2sq += v2 * v2;
    se1 += r.standard_errors[0] / sets;
    se2 += r.standard_errors[1] / sets;
  }
  const double sd1 = std::sqrt((sum1sq - sum1 * sum1 / sets) / (sets - 1));
  const double sd2 = std::sqrt((sum2sq - sum2 * sum2 / sets) / (sets - 1));
  std::printf(
      "coverage of the 95 %% intervals over %d sets: b1 %d, b2 %d, frame %d of %d; spread of "
      "the estimates / mean se: b1 %.3g / %.3g, b2 %.3g / %.3g; at most %d iterations\n",
      sets, cover_b1, cover_b2, cover_frame, frame_total, sd1, se1, sd2, se2, max_iterations);
  EXPECT_GE(cover_b1, 32);  // 80 %
  EXPECT_GE(cover_b2, 32);
  EXPECT_GE(cover_frame, static_cast<int>(0.8 * frame_total));
  // The standard error predicts the spread of the estimates (loosely: 40 sets).
  EXPECT_GT(sd1 / se1, 0.6);
  EXPECT_LT(sd1 / se1, 1.6);
  EXPECT_GT(sd2 / se2, 0.6);
  EXPECT_LT(sd2 / se2, 1.6);
}

TEST(Shape, NoisyDataAndTheTorsionlessComparison) {
  const kinematics::RobotSpec nominal = test::seedPrototypeSpec();
  const PhysicalParameters p = physicalParameters(nominal);
  const double b1 = 1.3 * p.b1.nominal, b2 = 0.8 * p.b2.nominal;
  const kinematics::RobotModel truth(specWithParameters(nominal, b1, b2, p.B.nominal));
  const std::vector<ShapeMeasurement> d = shapeData(truth, trueFrame(), 0.2e-3, 5);
  const ShapeFitResult r =
      fitShape(nominal, kinematics::TorsionModel::Transmission, d, trueFrame());
  ASSERT_EQ(r.status, FitStatus::Ok) << r.message;
  std::printf("noise 0.2 mm: b1 %.6g (true %.6g), b2 %.6g (true %.6g), mean tip %.3g -> %.3g m\n",
              r.fitted_parameters[0], b1, r.fitted_parameters[1], b2, r.mean_tip_error_before,
              r.mean_tip_error_after);
  EXPECT_NEAR(r.fitted_parameters[0], b1, 0.1 * b1);
  EXPECT_NEAR(r.fitted_parameters[1], b2, 0.1 * b2);
  EXPECT_LT(r.mean_tip_error_after, r.mean_tip_error_before);
  EXPECT_LT(r.mean_tip_error_after, 0.5e-3);
  const ShapeFitResult rigid = fitShape(nominal, kinematics::TorsionModel::Rigid, d, trueFrame());
  ASSERT_NE(rigid.status, FitStatus::NotConverged) << rigid.message;
  std::printf("torsionless: B %.6g, mean tip %.3g m\n", rigid.fitted_parameters[0],
              rigid.mean_tip_error_after);
  EXPECT_GT(rigid.sum_after, r.sum_after);  // the seed's evidence that torsion matters
  ASSERT_EQ(rigid.standard_errors.size(), 1u);
  EXPECT_EQ(rigid.coordinate_names.front(), "log_B");
  EXPECT_GT(rigid.standard_errors[0], 0.0);
  EXPECT_LT(rigid.ci95[0][0], rigid.fitted_parameters[0]);
  EXPECT_GT(rigid.ci95[0][1], rigid.fitted_parameters[0]);
}

TEST(Shape, RotationStaysWithinItsBound) {
  const kinematics::RobotSpec nominal = test::seedPrototypeSpec();
  const kinematics::RobotModel truth(nominal);
  const std::vector<ShapeMeasurement> d = shapeData(truth, trueFrame(), 0.0, 1);
  BaseFrame start = trueFrame();
  start.rotation += Eigen::Vector3d(0.3, 0.0, 0.0);
  ShapeFitOptions o;
  o.rotation_radius = 0.1;
  const ShapeFitResult r = fitShape(nominal, kinematics::TorsionModel::Transmission, d, start, o);
  EXPECT_TRUE(r.rotation_at_bound);
  EXPECT_LE((r.fitted_frame.rotation - start.rotation).norm(), 0.1 * (1 + 1e-12));
  EXPECT_FALSE(r.intervals_valid);  // the linearisation ignores the active bound
}

TEST(Shape, BadDataAreRefused) {
  const kinematics::RobotSpec nominal = test::seedPrototypeSpec();
  const kinematics::RobotModel truth(nominal);
  std::vector<ShapeMeasurement> d = shapeData(truth, trueFrame(), 0.0, 1);
  std::vector<ShapeMeasurement> two(d.begin(), d.begin() + 2);
  EXPECT_THROW(fitShape(nominal, kinematics::TorsionModel::Transmission, two, trueFrame()), Error);
  d[4].measured.x() = std::nan("");
  EXPECT_THROW(fitShape(nominal, kinematics::TorsionModel::Transmission, d, trueFrame()), Error);
  d[4].measured.x() = 0.0;
  d[5].arc_length = 1.0;  // beyond the tip
  EXPECT_THROW(predictPoints(truth, d, trueFrame()), Error);
  // A single configuration cannot separate b1, b2 from the frame: ill-conditioned.
  std::vector<ShapeMeasurement> one(d.begin(), d.begin() + 3);
  const ShapeFitResult r =
      fitShape(nominal, kinematics::TorsionModel::Transmission, one, trueFrame());
  EXPECT_EQ(r.status, FitStatus::IllConditioned) << r.message;
}

}  // namespace
