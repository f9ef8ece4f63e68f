/// \file
/// Length units and exact decimal number handling (length_unit.hpp).

#include "cannula/io/length_unit.hpp"

#include <charconv>
#include <cmath>
#include <locale>
#include <sstream>

#include "cannula/error.hpp"

namespace cannula::io {

namespace {

struct UnitRow {
  const char* name;
  double metres;
  bool decimal;
  int exponent;
};

constexpr UnitRow kUnits[] = {
    {"m", 1.0, true, 0},    {"cm", 1e-2, true, -2},   {"mm", 1e-3, true, -3},
    {"um", 1e-6, true, -6}, {"in", 0.0254, false, 0},
};

}  // namespace

LengthUnit LengthUnit::of(const std::string& name, const std::string& context) {
  for (const UnitRow& u : kUnits) {
    if (name == u.name) {
      LengthUnit unit;
      unit.name = u.name;
      unit.metres = u.metres;
      unit.decimal = u.decimal;
      unit.exponent = u.exponent;
      return unit;
    }
  }
  throw Error(context + ": unknown length unit '" + name + "' (expected m, cm, mm, um or in)");
}

double LengthUnit::toMetres(std::string_view text, double value) const {
  return decimal ? shiftDecimal(text, value, exponent) : value * metres;
}

double LengthUnit::toPerMetre(std::string_view text, double value) const {
  return decimal ? shiftDecimal(text, value, -exponent) : value / metres;
}

double metresPerUnit(const std::string& unit, const std::string& context) {
  return LengthUnit::of(unit, context).metres;
}

std::errc parseDecimal(std::string_view text, double& value) {
  if (text.size() > 1 && text.front() == '+' && text[1] != '-' && text[1] != '+') {
    text.remove_prefix(1);
  }
  const auto [end, ec] =
      std::from_chars(text.data(), text.data() + text.size(), value, std::chars_format::general);
  if (end != text.data() + text.size()) return std::errc::invalid_argument;
  return ec;
}

double shiftDecimal(std::string_view text, double value, int shift) {
  if (shift == 0) return value;
  const std::size_t e = text.find_first_of("eE");
  const std::string mantissa(text.substr(0, e));
  long exponent = 0;
  if (e != std::string_view::npos) {
    std::string_view exp_text(text);
    exp_text.remove_prefix(e + 1);
    if (!exp_text.empty() && exp_text.front() == '+') exp_text.remove_prefix(1);
    const auto [end, ec] =
        std::from_chars(exp_text.data(), exp_text.data() + exp_text.size(), exponent);
    if (ec != std::errc() || end != exp_text.data() + exp_text.size()) {
      return value * std::pow(10.0, shift);
    }
  }
  double shifted = 0.0;
  if (parseDecimal(mantissa + "e" + std::to_string(exponent + shift), shifted) != std::errc() ||
      !std::isfinite(shifted)) {
    return value * std::pow(10.0, shift);
  }
  return shifted;
}

std::string formatNumber(double value) { return numberText(value); }

}  // namespace cannula::io
