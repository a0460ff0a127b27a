#include "hal/projector.h"

namespace seamhead::hal {

const char* IlluminationName(Illumination what) {
  switch (what) {
    case Illumination::kPattern:
      return "pattern";
    case Illumination::kUniform:
      return "uniform";
    case Illumination::kDark:
      return "dark";
  }
  return "?";
}

}  // namespace seamhead::hal
