/// \file
/// The `cannula check` subcommand: one configuration checked against a scene (see commands.hpp
/// for units, output and exit codes).

#include <algorithm>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "cannula/environment/capsules.hpp"
#include "cannula/environment/plausibility.hpp"
#include "cannula/environment/scene.hpp"
#include "cannula/error.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/kinematics/stability.hpp"
#include "cannula/planning/validity.hpp"
#include "command_support.hpp"
#include "commands.hpp"
#include "exit_codes.hpp"

namespace cannula::cli {

namespace {

using json = nlohmann::json;
using kinematics::Configuration;
using kinematics::RobotModel;

struct CheckArgs {
  std::string scene, translation, rotation, capsule_length, clearance, min_margin;
  bool json = false;
};

/// `cannula check`: the state turned from rest to the given configuration, checked against the
/// scene: collision, clearance and where, and whether the base is inside the lumen; and whether
/// it is valid as `plan` judges a state (planning::MotionChecker::checkState: no snap from rest,
/// stability margin at least --min-margin, clearance above --clearance, base inside; plan's
/// defaults 0.05 and 0.2 mm), so that a state check passes exactly where plan accepts it as a
/// start. Lengths on the command line and in the output are in the scene's length_unit. Returns
/// kExitOk for a valid state, kExitConfigurationInvalid (the result still printed) otherwise.
/// JSON: `valid` and `state_status` (planning::toString(StateStatus)) with `state_message`,
/// `collision_free` (no contact and the base inside: the geometry alone), `stability_margin`,
/// `checked_against` (clearance, min_margin); `base_inside` is true when the scene declares no
/// lumen (`has_lumen` false); `clearance` is null when the scene has no obstacle (the text says
/// "no obstacles in the scene").
int runCheck(const CheckArgs& a) {
  const environment::Scene scene = environment::Scene::load(a.scene);
  const RobotModel& model = scene.robot();
  const LengthScale scale = LengthScale::of(scene.lengthUnit(), a.scene + ": length_unit");
  warn(environment::sceneWarnings(scene, scale.unit, scale.metres));
  const int n = model.tubeCount();
  Configuration q;
  q.translation = parseLengths(a.translation, "--translation", n, scale);
  q.rotation = parseAngles(a.rotation, "--rotation", n);
  double capsule_length = 2e-3;
  std::optional<Number> capsule_given;
  if (!a.capsule_length.empty()) {
    capsule_given = parsePositive(a.capsule_length, "--capsule-length");
    capsule_length = scale.toMetres(capsule_given->text, capsule_given->value);
  }
  planning::ValidityOptions validity = parseValidity(a.clearance, a.min_margin, scale);
  validity.max_capsule_length = capsule_length;
  json j = {{"command", "check"}, {"scene", a.scene}, {"length_unit", scale.unit}};
  j["translation"] = lengths(q.translation, scale);
  j["rotation_deg"] = degrees(q.rotation);
  kinematics::KinematicsData data(model);
  kinematics::FkResult fk;
  bool snapped = false;
  if (const int code = solveState(model, q, std::nullopt, scale, j, a.json, data, fk, &snapped);
      code != kExitOk)
    return code;
  if (capsule_given)
    requireAtMost({{[&](double l) { return environment::capsuleCount(model, data, l); },
                    environment::kMaxCapsules, "capsules"}},
                  *capsule_given, capsule_length, "--capsule-length", scale);
  environment::SceneChecker checker(scene, capsule_length);
  const environment::SceneCheck c = checker.check(data);
  // The state as plan judges it (its own turn from rest, margin and clearance).
  planning::MotionChecker states(scene, validity);
  const planning::StateCheck state = states.checkState(q, true);
  j["status"] = "ok";
  j["psi_deg"] = degrees(fk.psi);
  j["snapped"] = snapped;
  j["in_collision"] = c.contact.in_collision;
  j["base_inside"] = c.base_inside;  // true when the scene declares no lumen (see has_lumen)
  j["has_lumen"] = scene.hasLumen();
  j["valid"] = state.valid();
  j["state_status"] = planning::toString(state.status);
  j["state_message"] = state.message;
  j["collision_free"] = c.valid();
  // The margin judged (the checker's canonical state, when it got that far), else this state's.
  j["stability_margin"] = state.hasCanonicalState()
                              ? state.state.stability_margin
                              : kinematics::stabilityMargin(model, data, fk.psi);
  j["checked_against"] = {{"clearance", number(scale.fromMetres(validity.clearance))},
                          {"min_margin", validity.min_margin}};
  j["clearance"] = number(scale.fromMetres(c.contact.clearance));
  j["closest_arc_length"] = c.contact.closest_capsule >= 0
                                ? json(scale.fromMetres(c.contact.closest_arc_length))
                                : json(nullptr);
  j["capsule_error"] = scale.fromMetres(c.capsule_error);
  json contacts = json::array();
  for (const environment::CapsuleContact& k : c.contact.contacts)
    contacts.push_back({{"capsule", k.capsule},
                        {"arc_length", scale.fromMetres(k.arc_length)},
                        {"point", position(k.point, scale)}});
  j["contacts"] = contacts;
  j["walls"] = scene.walls().size();
  const int code = state.valid() ? kExitOk : kExitConfigurationInvalid;
  if (a.json) {
    emit(j);
    return code;
  }
  std::cout << "valid: "
            << (state.valid() ? std::string("yes")
                              : "no (" + std::string(planning::toString(state.status)) + ": " +
                                    state.message + ")")
            << '\n'
            << "stability margin: " << fmt(j["stability_margin"].get<double>()) << '\n'
            << "in collision: " << (c.contact.in_collision ? "yes" : "no") << '\n';
  if (scene.hasLumen())
    std::cout << "base inside the lumen: " << (c.base_inside ? "yes" : "no") << '\n';
  else
    std::cout << "base inside the lumen: no lumen declared\n";
  if (checker.hasObstacles()) {
    std::cout << "clearance: " << fmt(scale.fromMetres(c.contact.clearance)) << ' ' << scale.unit;
    if (!c.contact.in_collision && c.contact.closest_capsule >= 0)
      std::cout << " (closest at arc length " << fmt(scale.fromMetres(c.contact.closest_arc_length))
                << ' ' << scale.unit << " from the base)";
    std::cout << '\n';
  } else {
    std::cout << "clearance: no obstacles in the scene\n";
  }
  // Where the backbone touches: the arc lengths of the capsules in contact and the first one's
  // point (world frame).
  if (!c.contact.contacts.empty()) {
    double s_min = c.contact.contacts.front().arc_length, s_max = s_min;
    for (const environment::CapsuleContact& k : c.contact.contacts) {
      s_min = std::min(s_min, k.arc_length);
      s_max = std::max(s_max, k.arc_length);
    }
    std::cout << "contact: " << c.contact.contacts.size() << " capsule"
              << (c.contact.contacts.size() == 1 ? "" : "s") << " at arc length "
              << fmt(scale.fromMetres(s_min));
    if (s_max > s_min) std::cout << " to " << fmt(scale.fromMetres(s_max));
    std::cout << ' ' << scale.unit << " from the base; the first at ("
              << fmtList(position(c.contact.contacts.front().point, scale)) << ") " << scale.unit
              << '\n';
  }
  return code;
}

void registerCheck(CLI::App& app, Action& action) {
  auto args = std::make_shared<CheckArgs>();
  CLI::App* sub = app.add_subcommand(
      "check",
      "Check the robot turned from rest to a configuration against a scene: in_collision, "
      "clearance and the arc length where it is smallest, per-capsule contacts, base_inside, "
      "the stability margin, and whether the state is valid as plan judges one (valid, "
      "state_status: no snap from rest, margin at least --min-margin, clearance above "
      "--clearance, base inside the lumen; collision_free is the geometry alone). Lengths in "
      "the scene's length_unit. An invalid state is reported and exits " +
          std::to_string(kExitConfigurationInvalid) + ".");
  sub->footer(exitCodesText({{kExitOk, "valid"},
                             {kExitUsage},
                             {kExitOutsideLimits},
                             {kExitNotConverged, "turning from rest did not converge"},
                             {kExitConfigurationInvalid,
                              "invalid: in collision, within --clearance, below --min-margin, "
                              "snaps from rest, or the base outside the lumen (the result is "
                              "still printed)"},
                             {kExitInternal}}));
  sub->add_option("--scene", args->scene, "scene file (YAML)")->required();
  sub->add_option("--translation", args->translation,
                  "translations, one per tube (the scene's length unit)")
      ->required();
  sub->add_option("--rotation", args->rotation, "rotations, one per tube (deg)")->required();
  sub->add_option("--capsule-length", args->capsule_length,
                  "largest capsule length along the backbone (the scene's length unit; default "
                  "2 mm)");
  sub->add_option("--clearance", args->clearance,
                  "required clearance from the walls (the scene's length unit; default 0.2 mm, "
                  "plan's)");
  sub->add_option("--min-margin", args->min_margin,
                  "smallest stability margin accepted (0 to 1; default 0.05, plan's)");
  sub->add_flag("--json", args->json, kJsonHelp);
  sub->callback([args, &action] { action = [args] { return runCheck(*args); }; });
}

}  // namespace

void registerCheckCommand(CLI::App& app, Action& action) { registerCheck(app, action); }

}  // namespace cannula::cli
