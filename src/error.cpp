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

}  // namespace cannula
