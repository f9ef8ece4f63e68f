/// \file
/// Number text for messages (error.hpp).

#include "cannula/error.hpp"

#include <locale>
#include <sstream>

namespace cannula {

std::string numberText(double value) {
  std::ostringstream s;
  s.imbue(std::locale::classic());
  s << value;
  return s.str();
}

std::pair<std::string, std::string> distinctNumberTexts(double value, double bound, double scale) {
  value *= scale;
  bound *= scale;
  for (int digits = 6;; ++digits) {
    std::ostringstream a, b;
    a.imbue(std::locale::classic());
    b.imbue(std::locale::classic());
    a.precision(digits);
    b.precision(digits);
    a << value;
    b << bound;
    if (a.str() != b.str() || digits >= 17) return {a.str(), b.str()};
  }
}

}  // namespace cannula
