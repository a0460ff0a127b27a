// A simulated sensor head behind the HAL: two distorted pinhole cameras, a
// projector modelled as an inverse camera that casts shadows, and a camera
// trigger line. A frame is only exposed when the trigger line rises while the
// camera is started, and shows whatever the projector has selected then;
// sequence numbers and timestamps advance as on a real head.
//
// Image formation per pixel (radiance in units of full projector white):
//   L = albedo * (ambient + E_p * cos_i) + specular * E_p * (n.h)^shininess
// with E_p = projector radiance at the pixel's projector coordinate times an
// inverse-square falloff, zero in shadow. Then: camera blur (Gaussian),
// DN = gain * L + dark, shot + read noise, 8-bit quantisation, saturation.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <span>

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

  // Allocates every buffer and traces the scene once per camera pixel.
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

  struct PixelGeom {
    float u, v;    // projector pixel the surface point maps to (u < 0: not lit)
    float k_proj;  // radiance per unit projector radiance
    float k_amb;   // radiance from ambient light
  };
  struct CameraGeom {
    std::unique_ptr<PixelGeom[]> px;
    std::unique_ptr<Eigen::Vector3f[]> rays;  // unit-z ray of every pixel (camera frame)
    CameraModel model;                        // the model the rays were traced for
    Image<float> depth;
  };
  struct Slot {
    Image<std::uint8_t> left, right;
    hal::FrameInfo info;
    bool lent = false;
  };

  void TraceCamera(int cam);
  bool Lit(const Eigen::Vector3d& p_robot, const Eigen::Vector3d& n, double* cos_i, double* dist,
           Eigen::Vector2d* uv) const;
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
  SerialExecutor serial_;
  Executor* executor_ = &serial_;
  hal::SteadyClock steady_;
  hal::Clock* clock_ = &steady_;
  bool stalled_ = false;
  hal::CameraCounters counters_;
  Slot* exposing_ = nullptr;
  std::uint32_t exposing_seq_ = 0;
  std::unique_ptr<float[]> gauss_table_;
  // Projector radiance images: patterns, then one uniform full-white frame.
  std::unique_ptr<Image<float>[]> proj_images_;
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
