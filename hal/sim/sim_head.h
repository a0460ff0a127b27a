// A simulated sensor head behind the HAL: two distorted pinhole cameras, a
// projector modelled as an inverse camera that casts shadows, and a camera
// trigger line. A frame is only exposed when the trigger line rises while the
// camera is started, and shows whatever the projector has selected then;
// sequence numbers and timestamps advance as on a real head.
//
// Image formation per pixel (radiance in units of full projector white):
//   L = albedo * (ambient + E_p * cos_i) + specular * E_p * (n.h)^shininess
//       + glow + sum over taps of weight * (projector radiance at the tap)
// with E_p = projector radiance at the pixel's projector coordinate times an
// inverse-square falloff, zero in shadow. Then: camera blur (Gaussian),
// DN = gain * L + dark, shot + read noise, 8-bit quantisation, saturation.
//
// Optional effects, each off unless the rig or the scene asks for it (then
// the images are today's, bit for bit):
//  - interreflection (Scene::interreflection): one bounce of the projector's
//    light. Per pixel at Configure, with the surface point P and a point Q
//    another surface shows it: a diffuse term, K cosine-weighted hemisphere
//    directions, tap weight albedo_P * albedo_Q * cos_iQ * falloff_Q / K (the
//    Monte Carlo estimate of albedo_P * integral of L_Q cos / pi: energy-correct
//    in these units); and a glossy term, G directions of the Blinn-Phong lobe
//    about the mirrored view ray, weight specular_P * albedo_Q * cos_iQ *
//    falloff_Q / G: `specular` taken as the lobe's reflectance, whereas the
//    direct highlight keeps the unnormalized peak (a normalized lobe's point-
//    source highlight would be (shininess + 2) / 8 times brighter). Q's own
//    highlight toward P, ambient and glow light are not bounced;
//  - environment (Scene::environment): the ambient level and a point glow,
//    constant over the frames (folded into k_amb);
//  - defocus (Defocus in rig.h): the projector images are blurred at a few
//    sigma levels when loaded and the camera image at a few levels per frame;
//    each pixel mixes two neighbouring levels by its sigma (from the depth
//    of its surface point, in the projector's or the camera's frame);
//  - the true lenses' distortion beyond the 5-coefficient model (rig.h
//    ExtraDistortion) for the rays traced and the truth.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "algo/core/executor.h"
#include "algo/core/image.h"
#include "hal/camera.h"
#include "hal/clock.h"
#include "hal/digital_io.h"
#include "hal/projector.h"
#include "hal/sim/rig.h"
#include "hal/sim/scene.h"

namespace seamhead::sim {

class SimHead;

class SimTrigger final : public hal::DigitalOut {
 public:
  explicit SimTrigger(SimHead& head) : head_(head) {}

 private:
  Status DoSetState(bool active) override;
  SimHead& head_;
  bool state_ = false;
};

// Holds up to limits::kMaxPatternFrames patterns; a selection is on screen
// at once (WaitReady never waits).
class SimProjector final : public hal::Projector {
 public:
  explicit SimProjector(SimHead& head) : head_(head) {}

 private:
  int DoWidth() const override;
  int DoHeight() const override;
  int DoCapacity() const override;
  Status DoLoadPatterns(std::span<const Gray8> patterns) override;
  Status DoSelect(hal::Illumination what, int index) override;
  Status DoWaitReady(hal::TimeNs deadline) override;
  SimHead& head_;
};

// kQueueDepth buffers, lent by Acquire. With nothing queued, Acquire waits
// on the head's clock until the deadline, as a driver would.
class SimCamera final : public hal::StereoCamera {
 public:
  explicit SimCamera(SimHead& head) : head_(head) {}

 private:
  int DoWidth() const override;
  int DoHeight() const override;
  Status DoStart() override;
  Status DoStop() override;
  bool DoStarted() const override;
  Result<hal::StereoFrame> DoAcquire(hal::TimeNs deadline) override;
  Status DoRelease(const hal::StereoFrame& frame) override;
  int DoFlush() override;
  hal::CameraCounters DoCounters() const override;
  SimHead& head_;
};

class SimHead {
 public:
  SimHead() : trigger_(*this), projector_(*this), camera_(*this) {}

  // Allocates every buffer and traces the scene once per camera pixel. A
  // Configure that changes the projector's blur levels (its blur or defocus,
  // or the scene's depths with defocus on) drops the loaded patterns: load
  // them again.
  Status Configure(const RigConfig& rig, const Scene& scene);
  // Renders the two cameras of an exposure concurrently (as real sensors
  // expose together). Optional; must outlive the head.
  void SetExecutor(Executor* executor) { executor_ = executor ? executor : &serial_; }
  // The clock Acquire waits on (default: the steady clock). Must outlive the head.
  void SetClock(hal::Clock* clock) { clock_ = clock ? clock : &steady_; }
  // Fault injection: while stalled, triggers expose nothing (a camera that
  // stops delivering).
  void SetStalled(bool stalled) { stalled_ = stalled; }

  hal::DigitalOut& camera_trigger() { return trigger_; }
  hal::Projector& projector() { return projector_; }
  hal::StereoCamera& camera() { return camera_; }
  const RigConfig& rig() const { return rig_; }
  const Scene& scene() const { return scene_; }

  // What the configured rig and scene switch on (see the header comment).
  struct Effects {
    std::size_t taps = 0;            // interreflection taps, both cameras
    bool glow = false;               // the scene's glow source
    bool ambient_override = false;   // the scene's ambient level instead of the rig's
    int projector_blur_levels = 1;   // more than 1: projector defocus
    int camera_blur_levels = 1;      // more than 1: camera defocus
    bool lens_beyond_model = false;  // a true lens with terms beyond the 5-coefficient model
  };
  Effects effects() const;

  struct Truth {
    bool hit = false;
    Eigen::Vector3d point_left = Eigen::Vector3d::Zero();  // mm, left camera frame
    bool lit = false;                                      // projector light reaches the point
    bool seen_by_right = false;                            // inside the right image and not occluded
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();      // unit surface normal, robot frame, toward the left camera
    int object = -1;                                       // scene object hit
    int face = 0;  // box: 0..5 = -x +x -y +y -z +z face; cylinder: 0 side, 1 cap -z, 2 cap +z; plane: 0
  };
  // Ground truth along a ray from the left camera centre (left camera frame).
  Truth TraceLeftRay(const Eigen::Vector3d& dir_left) const;
  // Ground-truth depth (z, mm, camera frame) of every raw pixel; 0 = no surface.
  ImageView<const float> depth(int camera) const { return geom_[camera].depth.view(); }

  std::uint32_t dropped_frames() const { return dropped_; }
  std::uint32_t ignored_triggers() const { return ignored_triggers_; }

 private:
  friend class SimTrigger;
  friend class SimProjector;
  friend class SimCamera;
  static constexpr int kQueueDepth = 4;

  static constexpr int kMaxBlurLevels = 4;

  struct PixelGeom {
    float u, v;    // projector pixel the surface point maps to (u < 0: not lit)
    float k_proj;  // radiance per unit projector radiance
    float k_amb;   // radiance from ambient light and the glow
  };
  // Light reaching a pixel by one bounce off another surface: weight times
  // the projector radiance at (u, v), blur level coordinate `level`.
  struct Tap {
    float u, v, weight, level;
  };
  struct CameraGeom {
    std::unique_ptr<PixelGeom[]> px;
    std::unique_ptr<Eigen::Vector3f[]> rays;  // unit-z ray of every pixel (camera frame)
    TrueLens lens;                            // the lens the rays were traced for
    Image<float> depth;
    // Optional effects; empty when off. Blur sigmas (px) while tracing, level
    // coordinates (BlurLevels::Coordinate) once Configure has chosen the levels.
    Image<float> proj_level;  // of the pixel's surface point in the projector
    Image<float> cam_level;   // of the pixel in the camera
    std::vector<Tap> taps;    // interreflection: pixel i's are [tap_start[i], tap_start[i + 1])
    std::unique_ptr<std::uint32_t[]> tap_start;
  };
  // The blur sigmas (px) an image is prepared at.
  struct BlurLevels {
    int count = 1;
    std::array<double, kMaxBlurLevels> sigma{};
    // lo alone when hi - lo is negligible, else 2..kMaxBlurLevels levels evenly from lo to hi.
    static BlurLevels Spanning(double lo, double hi);
    // l + f: levels l and l + 1 mixed by f so that the variances add up to sigma^2.
    float Coordinate(double sigma) const;
    bool operator==(const BlurLevels&) const = default;
  };
  // How the projector lights a surface point.
  struct ProjectorRay {
    double cos_i = 0, dist = 0;  // incidence cosine; distance from the projector centre, mm
    double z = 0;                // depth in the projector frame, mm
    Eigen::Vector2d uv = Eigen::Vector2d::Zero();
  };
  struct Slot {
    Image<std::uint8_t> left, right;
    hal::FrameInfo info;
    bool lent = false;
  };

  void TraceCamera(int cam);
  // False in shadow, facing away or outside the projector image.
  bool Lit(const Eigen::Vector3d& p_robot, const Eigen::Vector3d& n, ProjectorRay* ray) const;
  // Radiance from the light that does not change over the frames (ambient,
  // glow) at p, normal n, seen along dir.
  double SteadyRadiance(const Eigen::Vector3d& p, const Eigen::Vector3d& n, const Eigen::Vector3d& dir,
                        double albedo, const Material& mat) const;
  // Appends the interreflection taps of the surface point p (normal n, seen
  // along dir); jitter: the pixel's random bits for its glossy directions.
  void AddBounceTaps(const Eigen::Vector3d& p, const Eigen::Vector3d& n, const Eigen::Vector3d& dir,
                     double albedo, const Material& mat, std::uint32_t jitter, std::vector<Tap>* taps) const;
  // After tracing: the blur levels spanning the traced sigmas, which become level coordinates.
  void ChooseBlurLevels();
  void Expose();
  void Render(int cam, std::uint32_t seq, MutableGray8 out);
  static void RenderTask(void* self, int cam);

  RigConfig rig_;
  Scene scene_;
  SimTrigger trigger_;
  SimProjector projector_;
  SimCamera camera_;
  Eigen::Isometry3d robot_from_cam_[2];
  Eigen::Isometry3d proj_from_robot_;
  Eigen::Vector3d proj_centre_ = Eigen::Vector3d::Zero();  // projector centre, robot frame
  std::array<CameraGeom, 2> geom_;
  Image<float> render_[2], blur_tmp_[2];
  // Camera defocus: render_ is level 0, cam_levels_[cam][l - 1] level l.
  std::array<Image<float>, kMaxBlurLevels - 1> cam_levels_[2];
  BlurLevels proj_blur_, cam_blur_;
  // Interreflection: the sample patterns, (u1, u2) in [0, 1)^2 per direction
  // (the glossy one shifted per pixel).
  std::array<Eigen::Vector2d, Interreflection::kMaxDiffuseSamples> diffuse_samples_;
  std::array<Eigen::Vector2d, Interreflection::kMaxGlossySamples> glossy_samples_;
  SerialExecutor serial_;
  Executor* executor_ = &serial_;
  hal::SteadyClock steady_;
  hal::Clock* clock_ = &steady_;
  bool stalled_ = false;
  hal::CameraCounters counters_;
  Slot* exposing_ = nullptr;
  std::uint32_t exposing_seq_ = 0;
  std::unique_ptr<float[]> gauss_table_;
  // Projector radiance images: patterns, then one uniform full-white frame,
  // at each blur level (image i at level l: index l * (pattern_count_ + 1) + i).
  std::unique_ptr<Image<float>[]> proj_images_;
  BlurLevels loaded_blur_;  // the levels proj_images_ were blurred at
  int pattern_count_ = 0;
  hal::Illumination selected_ = hal::Illumination::kDark;
  int selected_index_ = 0;
  bool started_ = false;
  std::array<Slot, kQueueDepth> slots_;
  // Queued (delivered, not yet acquired) slots in arrival order.
  std::array<int, kQueueDepth> queue_{};
  int queue_head_ = 0, queue_size_ = 0;
  std::uint32_t sequence_ = 0, dropped_ = 0, ignored_triggers_ = 0;
  bool configured_ = false;
};

}  // namespace seamhead::sim
