// Capacities of the sensor head. Every buffer is sized from these and from
// the configuration once, at Configure(); nothing grows during a scan.
#pragma once

namespace seamhead::limits {

inline constexpr int kMaxImageWidth = 2048;                      // px
inline constexpr int kMaxImageHeight = 2048;                     // px
inline constexpr int kMaxPatternFrames = 32;                     // patterned frames per scan
inline constexpr int kMaxFramesPerScan = kMaxPatternFrames + 4;  // + uniform, dark
inline constexpr int kMaxDisparities = 512;                      // width of the disparity search
inline constexpr int kMaxWindowRadius = 5;                       // matcher window: (2r+1)^2 px
inline constexpr int kMaxPatternLevels = 10;                     // saw-tooth levels
inline constexpr int kMaxProjectorWidth = 4096;                  // px
inline constexpr int kMaxProjectorHeight = 4096;                 // px
inline constexpr int kMaxSceneObjects = 64;                      // simulated primitives

}  // namespace seamhead::limits

// Workpiece model (algo/segmentation.h, algo/workpiece_model.h).
namespace seamhead::limits {

inline constexpr int kMaxGrownPatches = 4096;        // segmentation: patches grown before merging
inline constexpr int kMaxRegions = 64;               // segmentation: region table after merging
inline constexpr int kMaxPatchAdjacencies = 8192;    // segmentation: pairs of touching patches
inline constexpr int kMaxPrimitives = kMaxRegions;   // workpiece model: one primitive per region
inline constexpr int kMaxFitPoints = 65536;          // points gathered for one surface fit

}  // namespace seamhead::limits

// Weld seam (algo/seam_*.h, algo/bspline.h).
namespace seamhead::limits {

inline constexpr int kMaxSeamPieces = 32;            // seam pieces of one image; pieces of one 3-D seam
inline constexpr int kMaxSeamRowCandidates = 64;     // edge pairs kept in one image row while tracing
inline constexpr int kMaxSeamSamples = 8192;         // 2-D samples (rows) of all pieces of one image
inline constexpr int kMaxSeamPoints = 8192;          // 3-D seam points of one scan
inline constexpr int kMaxSeamControlPoints = 512;    // B-spline control points of one seam curve
inline constexpr int kMaxSeamPathPoints = 4096;      // resampled points of one seam path (4 m at 1 mm)
inline constexpr int kMaxSeams = 16;                 // seams (and seam pieces) reported by one scan

}  // namespace seamhead::limits
