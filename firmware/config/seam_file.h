// Seam point files (docs/result.md, "seam_<i>.csv"): one point per line, `x_mm,y_mm,z_mm` in the robot
// base frame, ordered along the seam; lines starting with '#' and empty lines are ignored. A scan's
// `--out` folder holds one per seam; a job's taught seam (scan.yaml `job.taught_seam`) is such a file.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "algo/core/status.h"
#include "algo/seam_path.h"

namespace seamhead::fw {

// Start-up only (allocates). Errors name the file and line.
Result<std::vector<Eigen::Vector3d>> LoadSeamPoints(const std::string& path);

// Writes the path points of one seam.
Status WriteSeamPoints(const std::string& path, const SeamSet& seams, const Seam& seam);

// seam_0.csv, seam_1.csv, ... in `dir`, one per seam of the set.
Status WriteSeamFiles(const std::string& dir, const SeamSet& seams);

}  // namespace seamhead::fw
