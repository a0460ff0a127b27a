// The pattern projector. Patterns are uploaded once at configure time (as to
// a DLP controller's pattern memory); a scan then selects what the next
// trigger shows. Images are 8-bit, projector-sized.
#pragma once

#include <span>

#include "algo/core/image.h"
#include "algo/core/status.h"

namespace seamhead::hal {

enum class Illumination { kPattern, kUniform, kDark };

class Projector {
 public:
  virtual ~Projector() = default;
  int width() const { return DoWidth(); }
  int height() const { return DoHeight(); }

  // Configure time: stores the sequence; may allocate. Each image must be
  // width() x height().
  Status LoadPatterns(std::span<const Gray8> patterns) {
    for (std::size_t i = 0; i < patterns.size(); ++i)
      if (patterns[i].width != width() || patterns[i].height != height())
        return Status::Error(Code::kInvalidArgument, "pattern %zu is %dx%d, projector is %dx%d", i,
                             patterns[i].width, patterns[i].height, width(), height());
    return DoLoadPatterns(patterns);
  }
  // Chooses what is shown from the next trigger on: pattern `index`, a
  // uniform full-white field, or nothing (dark). Does not block.
  Status Select(Illumination what, int index = 0) { return DoSelect(what, index); }

 private:
  virtual int DoWidth() const = 0;
  virtual int DoHeight() const = 0;
  virtual Status DoLoadPatterns(std::span<const Gray8> patterns) = 0;
  virtual Status DoSelect(Illumination what, int index) = 0;
};

}  // namespace seamhead::hal
