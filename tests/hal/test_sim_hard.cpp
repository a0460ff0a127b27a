// Hard surfaces in the simulated head: interreflection, ambient glow, a
// highlight that clips some frames, defocus at the ends of the working range,
// a lens the 5-coefficient model does not describe. Each effect changes the
// image where it should and nowhere else, the rig and scene files without the
// new keys leave every effect off, the hard files load, bad keys are refused
// with one line naming the key. On the quarter-resolution rig (fast to trace).
// Built with SEAMHEAD_ALLOC_COUNTER (its own binary, support/alloc_counter.cpp):
// only the test that exposures with every effect on allocate nothing.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "firmware/targets/sim/sim_files.h"
#include "hal/sim/sim_head.h"
#include "sim_fixtures.h"
#include "test_util.h"
#ifdef SEAMHEAD_ALLOC_COUNTER
#include "alloc_counter.h"
#endif

namespace seamhead::test_sim_hard {
namespace {

const std::string kSrc = SEAMHEAD_SOURCE_DIR;

// Projector-sized test patterns: 0 a ramp 0..254 over 128 px, 1 its inverse,
// 2 square stripes of 32 px.
struct Patterns {
  std::vector<Image<std::uint8_t>> images;
  std::vector<Gray8> views;
};
Patterns TestPatterns(const sim::ProjectorModel& pm) {
  Patterns p;
  p.images.resize(3);
  for (int i = 0; i < 3; ++i) {
    p.images[i].Allocate(pm.width, pm.height);
    for (int y = 0; y < pm.height; ++y)
      for (int x = 0; x < pm.width; ++x) {
        const int ramp = 2 * (x % 128), stripe = (x / 16) % 2 ? 255 : 0;
        p.images[i].view().at(x, y) = static_cast<std::uint8_t>(i == 2 ? stripe : i == 1 ? 254 - ramp : ramp);
      }
    p.views.push_back(p.images[i].view());
  }
  return p;
}

// Configures the head, loads the patterns and starts the camera.
void Prepare(sim::SimHead& head, const sim::RigConfig& rig, const sim::Scene& scene, const Patterns& p) {
  const Status s = head.Configure(rig, scene);
  ASSERT_TRUE(s.ok()) << s.message();
  ASSERT_TRUE(head.projector().LoadPatterns(p.views).ok());
  ASSERT_TRUE(head.camera().Start().ok());
}

#ifndef SEAMHEAD_ALLOC_COUNTER

// One exposure of what the projector shows: the left image.
Image<std::uint8_t> Shot(sim::SimHead& head, hal::Illumination what, int index = 0) {
  hal::SteadyClock clock;
  Image<std::uint8_t> img;
  img.Allocate(head.rig().left.width, head.rig().left.height);
  EXPECT_TRUE(head.projector().Select(what, index).ok());
  EXPECT_TRUE(head.camera_trigger().Pulse(clock, 10).ok());
  Result<hal::StereoFrame> f = head.camera().Acquire(clock.DeadlineIn(0));
  EXPECT_TRUE(f.ok());
  if (!f.ok()) return img;
  for (int y = 0; y < f->left.height; ++y) std::memcpy(img.view().row(y), f->left.row(y), f->left.width);
  EXPECT_TRUE(head.camera().Release(*f).ok());
  return img;
}

// The quarter rig without noise: two renders differ by their signal alone
// (and 8-bit rounding).
sim::RigConfig QuietRig() {
  sim::RigConfig rig = test::QuarterRig();
  rig.radiometry.read_noise_dn = 0;
  rig.radiometry.electrons_per_dn = 1e12;
  return rig;
}

// The surface point a left pixel sees, robot frame; false for none.
bool SeenAt(const sim::SimHead& head, int x, int y, Eigen::Vector3d* robot, int* object) {
  const sim::RigConfig& rig = head.rig();
  const sim::SimHead::Truth t = head.TraceLeftRay(rig.lens(0).Ray({double(x), double(y)}));
  if (!t.hit) return false;
  *robot = rig.robot_from_head * rig.head_from_left * t.point_left;
  *object = t.object;
  return true;
}

struct Mean {
  double sum = 0;
  int n = 0;
  void Add(double v) {
    sum += v;
    ++n;
  }
  double value() const { return n ? sum / n : NAN; }
};

TEST(SimHard, DefaultFilesLeaveEveryEffectOff) {
  const sim::RigConfig rig = test::QuarterRig();
  EXPECT_FALSE(rig.left_extra.any() || rig.right_extra.any());
  EXPECT_FALSE(rig.projector.defocus.on() || rig.radiometry.defocus.on());
  for (const char* name : {"plate", "fillet", "box", "lap", "s_seam", "pipe_butt", "saddle", "fixture"}) {
    const sim::Scene scene = test::ReferenceScene(name);
    EXPECT_FALSE(scene.interreflection().on()) << name;
    EXPECT_FALSE(scene.environment().glow || scene.environment().ambient) << name;
  }
  for (const char* name : {"plate", "fillet", "box"}) {
    sim::SimHead head;
    ASSERT_TRUE(head.Configure(rig, test::ReferenceScene(name)).ok());
    const sim::SimHead::Effects e = head.effects();
    EXPECT_EQ(e.taps, 0u) << name;
    EXPECT_FALSE(e.glow || e.ambient_override || e.lens_beyond_model) << name;
    EXPECT_EQ(e.projector_blur_levels, 1) << name;
    EXPECT_EQ(e.camera_blur_levels, 1) << name;
  }
  // The true calibration of a rig without extra terms is its own models, bit for bit, and the true
  // lens projects and traces as the model does.
  const StereoCalibration c = sim::TrueCalibration(rig);
  for (const auto& [fit, m] : {std::pair{c.left, rig.left}, std::pair{c.right, rig.right}}) {
    EXPECT_EQ(std::memcmp(&fit, &m, sizeof m), 0);
    const sim::TrueLens lens{m, {}};
    for (const Eigen::Vector2d& px :
         {Eigen::Vector2d(0, 0), Eigen::Vector2d(17.25, 200.5), Eigen::Vector2d(319, 255)}) {
      EXPECT_EQ(lens.Ray(px), m.Ray(px));
      EXPECT_EQ(lens.Project(Eigen::Vector3d(px.x() - 160, px.y() - 128, 600)),
                m.Project(Eigen::Vector3d(px.x() - 160, px.y() - 128, 600)));
    }
  }
}

TEST(SimHard, HardFilesLoadWithTheirEffects) {
  auto hard = fw::LoadRig(kSrc + "/config/rig-hard.yaml");
  ASSERT_TRUE(hard.ok()) << hard.status().message();
  EXPECT_EQ(hard->projector.gamma, 2.6);
  EXPECT_TRUE(hard->projector.defocus.on() && hard->radiometry.defocus.on());
  EXPECT_EQ(hard->projector.defocus.focus_mm, 600);
  EXPECT_TRUE(hard->left_extra.any() && hard->right_extra.any());
  // Apart from the hard parts, the default rig.
  auto plain = fw::LoadRig(kSrc + "/config/rig.yaml");
  ASSERT_TRUE(plain.ok());
  EXPECT_EQ(std::memcmp(&hard->left, &plain->left, sizeof plain->left), 0);
  EXPECT_TRUE(hard->head_from_right.isApprox(plain->head_from_right, 1e-15));

  const sim::Scene fillet = test::ReferenceScene("hard_fillet");
  EXPECT_EQ(fillet.interreflection().diffuse_samples, 16);
  EXPECT_EQ(fillet.interreflection().glossy_samples, 4);
  EXPECT_EQ(fillet.seam_count(), 1);
  const sim::Scene glow = test::ReferenceScene("hard_glow");
  ASSERT_TRUE(glow.environment().glow && glow.environment().ambient);
  EXPECT_EQ(*glow.environment().ambient, 0.12);
  EXPECT_TRUE(glow.environment().glow_position_mm.isApprox(Eigen::Vector3d(150, -90, 0)));
  const sim::Scene dark = test::ReferenceScene("hard_dark");
  EXPECT_GE(dark.object(0).material.albedo, 0.05);
  EXPECT_LE(dark.object(0).material.albedo, 0.08);
  const sim::Scene spec = test::ReferenceScene("hard_specular");
  EXPECT_NEAR(spec.object(0).pose.linear().col(2).z(), 1.0, 1e-12) << "a plate lying flat";
  EXPECT_GE(spec.object(0).material.specular, 0.5);

  // Through the quarter rig: the fillet has taps, the dark plate swings little (a fifth of the
  // default plate's swing, well under 40 DN).
  sim::SimHead head;
  ASSERT_TRUE(head.Configure(test::QuarterRig(), fillet).ok());
  EXPECT_GT(head.effects().taps, 100000u);
  const Patterns p = TestPatterns(head.rig().projector);
  const auto swing = [&](const char* name) {
    Prepare(head, QuietRig(), test::ReferenceScene(name), p);
    const Image<std::uint8_t> white = Shot(head, hal::Illumination::kUniform);
    const Image<std::uint8_t> off = Shot(head, hal::Illumination::kDark);
    Mean m;
    for (int y = 100; y < 156; ++y)
      for (int x = 130; x < 190; ++x) m.Add(white.view().at(x, y) - off.view().at(x, y));
    return m.value();
  };
  const double dark_swing = swing("hard_dark"), plate_swing = swing("plate");
  std::printf("full-white swing: hard_dark %.1f DN, plate %.1f DN\n", dark_swing, plate_swing);
  EXPECT_LT(dark_swing, 40);
  EXPECT_GT(dark_swing, 12);
  EXPECT_NEAR(dark_swing / plate_swing, 0.06 / 0.45, 0.03);
}

TEST(SimHard, BadKeysNameTheKey) {
  const std::string dir = test::TempDir("hard");
  std::string rig_text;
  {
    std::ifstream in(kSrc + "/config/rig.yaml");
    rig_text.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  const auto with = [&](const std::string& from, const std::string& to) {
    std::string s = rig_text;
    const std::size_t at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return s.replace(at, from.size(), to);
  };
  const std::string gamma = "  gamma: 2.2\n", blur = "  blur_sigma_px: 0.8      # lens";
  const std::string left = "  left:  {fx: 1600.0,";
  const std::vector<std::pair<std::string, std::string>> rigs = {
      {with(gamma, "  gamma: 0\n"), "projector.gamma"},
      {with(gamma, gamma + "  defocus_px_mm: -5\n  focus_mm: 600\n"), "projector.defocus_px_mm"},
      {with(gamma, gamma + "  defocus_px_mm: 5000\n"), "projector.focus_mm"},
      {with(blur, "  defocus_px_mm: 4000\n  focus_mm: -1\n" + blur), "radiometry.focus_mm"},
      {with(left, "  left:  {extra_dist: [1, 2], fx: 1600.0,"), "cameras.left.extra_dist"},
      {with(left, "  left:  {extra_dist: {s1: abc}, fx: 1600.0,"), "cameras.left.extra_dist.s1"},
  };
  const std::string plate =
      "objects:\n  - type: plane\n    size_mm: [400, 250]\n    position_mm: [0, 0, 0]\n";
  const std::vector<std::pair<std::string, std::string>> scenes = {
      {plate + "environment: 3\n", "environment"},
      {plate + "environment: {ambient: -0.1}\n", "environment.ambient"},
      {plate + "environment: {glow: {position_mm: [0, 0], power: 1}}\n", "environment.glow.position_mm"},
      {plate + "environment: {glow: {position_mm: [0, 0, 9], power: -1}}\n", "environment.glow.power"},
      {plate + "environment: {glow: {position_mm: [0, 0, 9]}}\n", "environment.glow.power"},
      {plate + "interreflection: {diffuse_samples: 65}\n", "interreflection.diffuse_samples"},
      {plate + "interreflection: {glossy_samples: -1}\n", "interreflection.glossy_samples"},
      {plate + "interreflection: [16, 4]\n", "interreflection"},
  };
  // Each file is refused with one line naming the file and the key.
  int i = 0;
  const auto expect_refused = [&](const std::string& text, const std::string& key, bool rig) {
    const std::string path = test::WriteFile(dir, (rig ? "r" : "s") + std::to_string(i++) + ".yaml", text);
    const Status st = rig ? fw::LoadRig(path).status() : fw::LoadScene(path).status();
    ASSERT_FALSE(st.ok()) << key;
    const std::string msg = st.message();
    EXPECT_TRUE(test::Contains(msg, path) && test::Contains(msg, "'" + key + "'")) << key << " / " << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  };
  for (const auto& [text, key] : rigs) expect_refused(text, key, true);
  for (const auto& [text, key] : scenes) expect_refused(text, key, false);
  // The head refuses what a file could not say either.
  sim::Scene scene;
  EXPECT_EQ(scene.SetInterreflection({sim::Interreflection::kMaxDiffuseSamples + 1, 0, 1}).code(),
            Code::kInvalidArgument);
  sim::RigConfig rig = test::QuarterRig();
  rig.radiometry.defocus.defocus_px_mm = 100;
  sim::SimHead head;
  EXPECT_EQ(head.Configure(rig, test::ReferenceScene("plate")).code(), Code::kInvalidArgument);
}

TEST(SimHard, InterreflectionBrightensTheInnerCornerOnly) {
  const sim::RigConfig rig = QuietRig();
  const sim::Scene plain = test::ReferenceScene("fillet");
  sim::SimHead off_head;
  const Patterns p = TestPatterns(rig.projector);
  Prepare(off_head, rig, plain, p);
  const Image<std::uint8_t> off = Shot(off_head, hal::Illumination::kUniform);
  // Mean brightening (DN, uniform frame) on the plates near the corner line (x = 0, z = -20), far up
  // the plates, and on the table far from the joint.
  const auto brightening = [&](const sim::Interreflection& ir, double* near, double* far, double* table) {
    sim::Scene scene = plain;
    ASSERT_TRUE(scene.SetInterreflection(ir).ok());
    sim::SimHead head;
    Prepare(head, rig, scene, p);
    EXPECT_GT(head.effects().taps, 0u);
    const Image<std::uint8_t> on = Shot(head, hal::Illumination::kUniform);
    Mean n, f, t;
    for (int y = 0; y < rig.left.height; ++y)
      for (int x = 0; x < rig.left.width; ++x) {
        Eigen::Vector3d q;
        int object = -1;
        if (!SeenAt(head, x, y, &q, &object) || std::abs(q.y()) > 100) continue;
        const double d = on.view().at(x, y) - off.view().at(x, y);
        EXPECT_GE(d, -1) << x << "," << y;  // one bounce only adds light
        const double corner = std::hypot(q.x(), q.z() + 20);
        if (object > 0 && corner < 20) n.Add(d);
        if (object > 0 && corner > 70) f.Add(d);
        if (object == 0 && std::abs(q.x()) > 180) t.Add(d);
      }
    ASSERT_GT(n.n, 300);
    ASSERT_GT(f.n, 300);
    ASSERT_GT(t.n, 1000);
    *near = n.value();
    *far = f.value();
    *table = t.value();
  };
  double near, far, table;
  brightening({16, 0, 1}, &near, &far, &table);  // diffuse: the other face's glow, strongest in the corner
  std::printf("diffuse: +%.1f DN near the corner, +%.1f far up the plates, +%.2f on the far table\n", near,
              far, table);
  EXPECT_GT(near, 12);
  EXPECT_GT(near, 1.8 * far);
  EXPECT_LT(table, 1.0);
  brightening({0, 8, 1}, &near, &far, &table);  // glossy: the other face mirrored, all along the plates
  std::printf("glossy:  +%.1f DN near the corner, +%.1f far up the plates, +%.2f on the far table\n", near,
              far, table);
  EXPECT_GT(near, 10);
  EXPECT_GT(far, 10);
  EXPECT_LT(table, 0.5);

  // An isolated plate has nothing to bounce off: no taps, the very same image.
  sim::Scene lone = test::ReferenceScene("plate");
  const Image<std::uint8_t> before = [&] {
    sim::SimHead head;
    Prepare(head, rig, lone, p);
    return Shot(head, hal::Illumination::kPattern, 0);
  }();
  ASSERT_TRUE(lone.SetInterreflection({16, 8, 1}).ok());
  sim::SimHead head;
  Prepare(head, rig, lone, p);
  EXPECT_EQ(head.effects().taps, 0u);
  const Image<std::uint8_t> after = Shot(head, hal::Illumination::kPattern, 0);
  EXPECT_EQ(std::memcmp(before.data(), after.data(), before.size()), 0);
}

TEST(SimHard, HighlightClipsTheBrightFramesOnly) {
  const sim::RigConfig rig = test::QuarterRig();  // with noise, as scanned
  const Patterns p = TestPatterns(rig.projector);
  // Pixels at 255 in one ramp frame and below 250 in the other; their centroid.
  const auto clipped = [&](const char* name, int* max_dark, Eigen::Vector2d* centroid) {
    sim::SimHead head;
    Prepare(head, rig, test::ReferenceScene(name), p);
    const Image<std::uint8_t> ramp = Shot(head, hal::Illumination::kPattern, 0);
    const Image<std::uint8_t> inverse = Shot(head, hal::Illumination::kPattern, 1);
    const Image<std::uint8_t> dark = Shot(head, hal::Illumination::kDark);
    int n = 0;
    *centroid = Eigen::Vector2d::Zero();
    for (int y = 0; y < rig.left.height; ++y)
      for (int x = 0; x < rig.left.width; ++x) {
        const int a = ramp.view().at(x, y), b = inverse.view().at(x, y);
        if ((a == 255 && b < 250) || (b == 255 && a < 250)) {
          ++n;
          *centroid += Eigen::Vector2d(x, y);
        }
      }
    *max_dark = *std::max_element(dark.data(), dark.data() + dark.size());
    if (n) *centroid /= n;
    return n;
  };
  int max_dark = 0;
  Eigen::Vector2d c;
  const int n = clipped("hard_specular", &max_dark, &c);
  // Where the projector's mirror image lies for the left camera: the plate point z = 0 on the line from
  // the camera to the projector mirrored in the plate.
  const Eigen::Vector3d cam = (rig.robot_from_head * rig.head_from_left).translation();
  Eigen::Vector3d mirrored = (rig.robot_from_head * rig.head_from_projector).translation();
  mirrored.z() = -mirrored.z();
  const Eigen::Vector3d spot = cam + cam.z() / (cam.z() - mirrored.z()) * (mirrored - cam);
  const Eigen::Vector2d expected =
      rig.left.Project((rig.robot_from_head * rig.head_from_left).inverse() * spot);
  std::printf(
      "highlight: %d px clipped in one ramp frame only, centred (%.0f, %.0f), mirror point (%.0f, %.0f)\n", n,
      c.x(), c.y(), expected.x(), expected.y());
  EXPECT_GT(n, 300);
  EXPECT_LT((c - expected).norm(), 25);
  EXPECT_LT(max_dark, 40) << "the dark frame clips nowhere";
  // The tilted plate keeps its highlight out of view.
  const int tilted = clipped("plate", &max_dark, &c);
  std::printf("tilted plate: %d px, centred (%.0f, %.0f)\n", tilted, c.x(), c.y());
  EXPECT_LT(tilted, n / 20);
}

TEST(SimHard, GlowAndAmbientRaiseTheDarkFrame) {
  const sim::RigConfig rig = QuietRig();
  const Patterns p = TestPatterns(rig.projector);
  const sim::Scene box = test::ReferenceScene("box");
  const auto shots = [&](const sim::Environment& env, Image<std::uint8_t>* dark, Image<std::uint8_t>* ramp) {
    sim::Scene scene = box;
    ASSERT_TRUE(scene.SetEnvironment(env).ok());
    sim::SimHead head;
    Prepare(head, rig, scene, p);
    *dark = Shot(head, hal::Illumination::kDark);
    *ramp = Shot(head, hal::Illumination::kPattern, 0);
  };
  Image<std::uint8_t> dark0, ramp0, dark_amb, ramp_amb, dark_glow, ramp_glow;
  shots({}, &dark0, &ramp0);
  sim::Environment ambient;
  ambient.ambient = 3 * rig.radiometry.ambient;
  shots(ambient, &dark_amb, &ramp_amb);
  sim::Environment glow;
  glow.glow = true;
  glow.glow_position_mm = Eigen::Vector3d(150, -90, 0);  // hard_glow.yaml's arc
  glow.glow_power = 0.012;
  shots(glow, &dark_glow, &ramp_glow);
  sim::SimHead head;  // for the truth
  ASSERT_TRUE(head.Configure(rig, box).ok());
  const double dark_dn = rig.radiometry.dark_dn;
  // The dark frame is ambient light alone: gain * albedo * ambient + dark.
  Mean base, base_model, tripled, tripled_model, near, far, offset_error;
  for (int y = 0; y < rig.left.height; y += 2)
    for (int x = 0; x < rig.left.width; x += 2) {
      Eigen::Vector3d q;
      int object = -1;
      if (!SeenAt(head, x, y, &q, &object)) continue;
      const double albedo = box.object(object).material.albedo;
      base.Add(dark0.view().at(x, y));
      base_model.Add(rig.radiometry.gain_dn * albedo * rig.radiometry.ambient + dark_dn);
      tripled.Add(dark_amb.view().at(x, y));
      tripled_model.Add(rig.radiometry.gain_dn * albedo * *ambient.ambient + dark_dn);
      const double raised = dark_glow.view().at(x, y) - dark0.view().at(x, y);
      const double d = (q - glow.glow_position_mm).norm();
      if (object == 0 && d < 80) near.Add(raised);
      if (d > 350) far.Add(raised);
      // Constant over the frames: the ramp frame is raised by the same amount (where nothing clips).
      if (ramp_glow.view().at(x, y) < 250)
        offset_error.Add(std::abs(ramp_glow.view().at(x, y) - ramp0.view().at(x, y) - raised));
    }
  std::printf(
      "dark frame: %.2f DN (model %.2f), ambient x3: %.2f DN (model %.2f); glow: +%.1f DN near it, "
      "+%.2f far; frame-to-frame %.2f DN\n",
      base.value(), base_model.value(), tripled.value(), tripled_model.value(), near.value(), far.value(),
      offset_error.value());
  EXPECT_NEAR(base.value(), base_model.value(), 0.6);  // 8-bit rounding of a constant
  EXPECT_NEAR(tripled.value(), tripled_model.value(), 0.6);
  ASSERT_GT(near.n, 50);
  EXPECT_GT(near.value(), 40);
  ASSERT_GT(far.n, 1000);
  EXPECT_LT(far.value(), 1.0);
  EXPECT_LT(offset_error.value(), 0.6);
}

TEST(SimHard, DefocusBlursTheEndsMoreThanTheFocus) {
  // A plate tilted 25 degrees about y: 510 to 690 mm from the head across the image; its printed
  // checker shows the camera's blur, the projected stripes the projector's.
  sim::Scene scene;
  sim::Primitive plate;
  plate.type = sim::Primitive::Type::kPlane;
  plate.size = Eigen::Vector3d(600, 500, 0);
  plate.pose.linear() = Eigen::AngleAxisd(25 * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
  plate.material = {0.45, 0.0, 20};
  plate.material.checker_mm = 12;
  plate.material.checker_cols = 40;
  plate.material.checker_rows = 30;
  plate.material.dark_albedo = 0.15;
  ASSERT_TRUE(scene.Add(plate).ok());
  const sim::RigConfig sharp = QuietRig();
  const Patterns p = TestPatterns(sharp.projector);
  // Mean squared horizontal gradient of the left image (about 1 / the blur's width, where edges do
  // not overlap) by camera depth band: near end, focus, far end.
  struct Bands {
    double near = 0, focus = 0, far = 0;
  };
  const auto gradients = [&](const sim::RigConfig& rig, hal::Illumination what, int index, int* levels) {
    sim::SimHead head;
    Prepare(head, rig, scene, p);
    *levels = std::max(head.effects().projector_blur_levels, head.effects().camera_blur_levels);
    const Image<std::uint8_t> img = Shot(head, what, index);
    Mean n, f, r;
    for (int y = 20; y < rig.left.height - 20; ++y)
      for (int x = 1; x + 1 < rig.left.width; ++x) {
        const double z = head.depth(0).at(x, y);
        const double g = img.view().at(x + 1, y) - img.view().at(x - 1, y);
        if (z > 515 && z < 545) n.Add(g * g);
        if (z > 595 && z < 605) f.Add(g * g);
        if (z > 650 && z < 690) r.Add(g * g);
      }
    EXPECT_GT(std::min({n.n, f.n, r.n}), 1000);
    return Bands{n.value(), f.value(), r.value()};
  };
  int levels = 0;
  sim::RigConfig cam = sharp;  // camera defocus: +1.6 px at 520 mm, +1.3 px at 690 mm
  cam.radiometry.defocus = {600, 6000};
  const Bands c0 = gradients(sharp, hal::Illumination::kUniform, 0, &levels);
  EXPECT_EQ(levels, 1);
  const Bands c1 = gradients(cam, hal::Illumination::kUniform, 0, &levels);
  EXPECT_GE(levels, 3);
  std::printf("camera defocus: gradient kept %.2f near, %.2f at focus, %.2f far (%d levels)\n",
              c1.near / c0.near, c1.focus / c0.focus, c1.far / c0.far, levels);
  EXPECT_GT(c1.focus / c0.focus, 0.9);
  EXPECT_LT(c1.near / c0.near, 0.7);
  EXPECT_LT(c1.far / c0.far, 0.7);

  plate.material.checker_mm = 0;  // the stripes on a plain plate
  scene = sim::Scene();
  ASSERT_TRUE(scene.Add(plate).ok());
  sim::RigConfig proj = sharp;  // projector defocus: +4.6 px at 520 mm, +3.9 px at 690 mm (projector px)
  proj.projector.defocus = {600, 18000};
  const Bands s0 = gradients(sharp, hal::Illumination::kPattern, 2, &levels);
  const Bands s1 = gradients(proj, hal::Illumination::kPattern, 2, &levels);
  EXPECT_GE(levels, 3);
  std::printf("projector defocus: gradient kept %.2f near, %.2f at focus, %.2f far (%d levels)\n",
              s1.near / s0.near, s1.focus / s0.focus, s1.far / s0.far, levels);
  EXPECT_GT(s1.focus / s0.focus, 0.9);
  EXPECT_LT(s1.near / s0.near, 0.7);
  EXPECT_LT(s1.far / s0.far, 0.7);
}

TEST(SimHard, LensBeyondTheModelLeavesASubpixelCalibrationResidual) {
  auto hard = fw::LoadRig(kSrc + "/config/rig-hard.yaml");
  ASSERT_TRUE(hard.ok()) << hard.status().message();
  const StereoCalibration calib = sim::TrueCalibration(*hard);
  for (int c = 0; c < 2; ++c) {
    const sim::TrueLens lens = hard->lens(c);
    double rms = 0;
    const CameraModel fit = sim::FitBrownModel(lens, &rms);
    // The calibration's model is the fit; the intrinsics are kept.
    const CameraModel& cal = c == 0 ? calib.left : calib.right;
    EXPECT_EQ(std::memcmp(&fit, &cal, sizeof fit), 0);
    EXPECT_EQ(fit.fx, lens.model.fx);
    EXPECT_EQ(fit.cy, lens.model.cy);
    double worst = 0;
    for (int y = 0; y < fit.height; y += 32)
      for (int x = 0; x < fit.width; x += 32) {
        const Eigen::Vector2d px(x, y);
        const Eigen::Vector3d ray = lens.Ray(px);
        EXPECT_LT((lens.Project(ray) - px).norm(), 1e-6);  // the true lens inverts itself
        worst = std::max(worst, (fit.Project(ray) - px).norm());
      }
    std::printf("%s lens: 5-coefficient fit residual %.3f px RMS, %.3f px worst\n", c == 0 ? "left" : "right",
                rms, worst);
    EXPECT_GT(rms, 0.05);
    EXPECT_LT(rms, 0.3);
    EXPECT_LT(worst, 1.0);
  }
  // The head traces its rays through the true lens, and the truth agrees with the image: the depth of a
  // pixel is the truth along the true lens's ray, not along the calibrated model's.
  sim::RigConfig rig = test::QuarterRig();
  rig.left_extra = {0, 0.02, 0, -0.015, 0};  // exaggerated: several px at the corners
  sim::SimHead head;
  sim::Scene scene;
  sim::Primitive slope;
  slope.type = sim::Primitive::Type::kPlane;
  slope.pose.linear() = Eigen::AngleAxisd(30 * M_PI / 180, Eigen::Vector3d::UnitX()).toRotationMatrix();
  ASSERT_TRUE(scene.Add(slope).ok());
  ASSERT_TRUE(head.Configure(rig, scene).ok());
  EXPECT_TRUE(head.effects().lens_beyond_model);
  const CameraModel fit = sim::FitBrownModel(rig.lens(0));
  for (const Eigen::Vector2d& px :
       {Eigen::Vector2d(5, 5), Eigen::Vector2d(300, 240), Eigen::Vector2d(160, 20)}) {
    const double z = head.depth(0).at(static_cast<int>(px.x()), static_cast<int>(px.y()));
    EXPECT_NEAR(head.TraceLeftRay(rig.lens(0).Ray(px)).point_left.z(), z, 1e-3);
    EXPECT_GT(std::abs(head.TraceLeftRay(fit.Ray(px)).point_left.z() - z), 0.05);
  }
}

#else  // SEAMHEAD_ALLOC_COUNTER

TEST(SimHardNoAlloc, ExposuresAllocateNothingWithEveryEffectOn) {
  sim::RigConfig rig = test::QuarterRig();
  rig.projector.gamma = 2.6;
  rig.projector.defocus = {600, 6000};
  rig.radiometry.defocus = {600, 4000};
  rig.left_extra = {0.4, 0.0015, 0, -0.001, 0};
  rig.right_extra = {-0.3, -0.001, 0.002, 0.0012, -0.001};
  sim::Scene scene = test::ReferenceScene("hard_fillet");
  sim::Environment env;
  env.ambient = 0.1;
  env.glow = true;
  env.glow_position_mm = Eigen::Vector3d(60, -40, 0);
  env.glow_power = 0.01;
  ASSERT_TRUE(scene.SetEnvironment(env).ok());
  sim::SimHead head;
  const Patterns p = TestPatterns(rig.projector);
  Prepare(head, rig, scene, p);
  const sim::SimHead::Effects e = head.effects();
  ASSERT_GT(e.taps, 0u);
  ASSERT_TRUE(e.glow && e.ambient_override && e.lens_beyond_model);
  ASSERT_GE(e.projector_blur_levels, 2);
  ASSERT_GE(e.camera_blur_levels, 2);
  hal::SteadyClock clock;
  Status failed = Status::Ok();
  const std::size_t before = test::AllocationCount();
  for (int k = 0; k < 10; ++k) {
    const hal::Illumination what = k < 6   ? hal::Illumination::kPattern
                                   : k < 8 ? hal::Illumination::kUniform
                                           : hal::Illumination::kDark;
    Status s = head.projector().Select(what, k % 3);
    if (s.ok()) s = head.camera_trigger().Pulse(clock, 10);
    Result<hal::StereoFrame> f = head.camera().Acquire(clock.DeadlineIn(0));
    if (s.ok()) s = f.ok() ? head.camera().Release(*f) : f.status();
    if (!s.ok() && failed.ok()) failed = s;
  }
  const std::size_t after = test::AllocationCount();
  EXPECT_TRUE(failed.ok()) << failed.message();
  EXPECT_EQ(after - before, 0u) << "10 exposures allocated " << (after - before) << " times";
}

#endif  // SEAMHEAD_ALLOC_COUNTER

}  // namespace
}  // namespace seamhead::test_sim_hard
