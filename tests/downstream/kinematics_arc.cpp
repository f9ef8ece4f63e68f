// Uses only cannula::kinematics (Eigen alone): a one-tube arc against its closed form.
#include <cannula/kinematics.hpp>
#include <cmath>
#include <cstdio>

int main() {
  using namespace cannula::kinematics;
  TubeSpec t;
  t.name = "arc";
  t.outer_diameter = 1e-3;
  t.inner_diameter = 0.5e-3;
  t.youngs_modulus = 58e9;
  t.shear_modulus = 58e9 / 2.7;
  t.sections = {{0.05, 0.0}, {0.08, 10.0}};
  const RobotModel model(RobotSpec{"arc", TorsionModel::Transmission, {t}});
  Configuration q;
  q.translation = TubeVector::Constant(1, -0.05);
  q.rotation = TubeVector::Zero(1);
  KinematicsData data(model);
  const FkResult fk = forwardKinematics(model, data, q);
  const double x = (1 - std::cos(0.8)) / 10.0, z = std::sin(0.8) / 10.0;
  const double err = std::hypot(fk.tip.translation().x() - x, fk.tip.translation().z() - z);
  std::printf("tip error %.3g m\n", err);
  return err < 1e-12 ? 0 : 1;
}
