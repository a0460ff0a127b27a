# The lowest layer: the vocabulary every layer speaks. Depends on nothing.
add_library(seamhead_core STATIC
  core/status.cpp
  core/thread_role.cpp)
target_include_directories(seamhead_core PUBLIC ${PROJECT_SOURCE_DIR})

# Pure algorithms: Eigen and the core only. No I/O, no HAL, no OpenCV.
add_library(seamhead_algo STATIC
  camera_model.cpp
  geometry.cpp
  patterns.cpp
  rectify.cpp
  stereo_rectify.cpp
  sssd.cpp
  speckle.cpp
  triangulate.cpp
  rigid_fit.cpp
  point_grid.cpp
  diffusion.cpp
  mesh.cpp
  fit_plane.cpp
  fit_quadric.cpp
  fit_cylinder.cpp
  min_area_rect.cpp
  segmentation.cpp
  workpiece_model.cpp
  seam_morphology.cpp
  seam_canny.cpp
  seam_spline.cpp
  seam_features.cpp
  seam_stereo.cpp
  bspline.cpp
  seam_intersect.cpp
  seam_offset.cpp
  seam_lap.cpp
  seam_extract.cpp)
target_link_libraries(seamhead_algo PUBLIC seamhead_core Eigen3::Eigen)

# ---- click-to-measure corners (algo/corner_measure) ----
target_sources(seamhead_algo PRIVATE corner_measure.cpp)
# ---- end corner_measure ----
