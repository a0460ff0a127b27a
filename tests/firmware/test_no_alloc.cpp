// Proves the scan path allocates nothing: every scan after Configure(), the
// first included, counting each heap allocation made by the scan thread and
// its workers (threads that declare themselves service threads may
// allocate: they are counted apart).
#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "alloc_counter.h"
#include "algo/core/thread_role.h"
#include "firmware/config/config_files.h"
#include "firmware/targets/sim/sim_files.h"
#include "firmware/targets/sim/sim_target.h"

namespace seamhead {
namespace {

const std::string kSrc = SEAMHEAD_SOURCE_DIR;

TEST(NoAlloc, EveryScanAfterConfigureAllocatesNothing) {
  auto rig = fw::LoadRig(kSrc + "/config/rig.yaml");
  ASSERT_TRUE(rig.ok()) << rig.status().message();
  auto scene = fw::LoadScene(kSrc + "/config/scenes/box.yaml");
  ASSERT_TRUE(scene.ok()) << scene.status().message();
  auto config = fw::LoadScanConfig(kSrc + "/config/scan.yaml");
  ASSERT_TRUE(config.ok()) << config.status().message();
  // Every stage on: smoothing, mesh, segmentation and fits included.
  config->smoothing.enabled = true;
  ASSERT_TRUE(config->mesh_enabled && config->workpiece_enabled);
  auto target = std::make_unique<fw::SimTarget>();
  ASSERT_TRUE(target->Configure(*rig, *scene, *config).ok());

  // A service thread allocating all along must not count against the scan.
  std::atomic<bool> stop{false};
  std::thread service([&] {
    SetCurrentThreadRole(ThreadRole::kService);
    while (!stop) {
      std::vector<int> v(100, 1);
      std::this_thread::yield();
    }
  });

  int first_valid = -1;
  for (int i = 0; i < 3; ++i) {
    fw::ScanReport r;
    const std::size_t before = test::AllocationCount();
    const Status s = target->engine().Scan(&r);
    const std::size_t after = test::AllocationCount();
    ASSERT_TRUE(s.ok()) << s.message();
    EXPECT_EQ(after - before, 0u) << "scan " << r.scan_id << " allocated " << (after - before) << " times";
    if (first_valid < 0) first_valid = r.valid_points;
    EXPECT_GT(r.valid_points, 100000);
    EXPECT_GE(target->engine().primitives().size(), 2u) << "the box and the table are modelled";
    EXPECT_GT(r.mesh_faces, 100000);
    EXPECT_NEAR(r.valid_points, first_valid, first_valid / 100) << "only the noise differs";
  }
  stop = true;
  service.join();
  EXPECT_GT(test::ServiceAllocationCount(), 0u) << "the service thread's allocations were not seen at all";
}

// The seam stages allocate nothing either: a butt seam found in the images with a job's taught seam (the
// fit-up check runs), and a lap seam from the workpiece model.
TEST(NoAlloc, SeamScansAfterConfigureAllocateNothing) {
  auto rig = fw::LoadRig(kSrc + "/config/rig.yaml");
  ASSERT_TRUE(rig.ok()) << rig.status().message();
  auto config = fw::LoadScanConfig(kSrc + "/config/scan.yaml");
  ASSERT_TRUE(config.ok()) << config.status().message();
  ASSERT_TRUE(config->seams_enabled && config->seams.butt && config->seams.gapless);
  // A taught seam: a straight line near the S-seam (the offset fit runs; its result does not matter here).
  std::shared_ptr<Eigen::Vector3d[]> taught(new Eigen::Vector3d[200]);
  for (int i = 0; i < 200; ++i) taught[i] = Eigen::Vector3d(0, -100 + i, 0);
  config->fit_up.taught_mm = taught;
  config->fit_up.taught_points = 200;
  config->fit_up.taught_file = "(test)";
  for (const char* name : {"s_seam", "lap"}) {
    auto scene = fw::LoadScene(kSrc + "/config/scenes/" + name + ".yaml");
    ASSERT_TRUE(scene.ok()) << scene.status().message();
    auto target = std::make_unique<fw::SimTarget>();
    ASSERT_TRUE(target->Configure(*rig, *scene, *config).ok());
    for (int i = 0; i < 2; ++i) {
      fw::ScanReport r;
      const std::size_t before = test::AllocationCount();
      const Status s = target->engine().Scan(&r);
      const std::size_t after = test::AllocationCount();
      ASSERT_TRUE(s.ok()) << s.message();
      EXPECT_EQ(after - before, 0u) << name << " scan " << r.scan_id << " allocated " << (after - before) << " times";
      const SeamSet& seams = target->engine().pipeline().seams();
      ASSERT_FALSE(seams.seams().empty()) << name << ": the seam stages found nothing, so proved nothing";
      EXPECT_EQ(seams.seams()[0].type, std::string(name) == "lap" ? SeamType::kLap : SeamType::kButt) << name;
      EXPECT_GT(r.ms.seam_detect + r.ms.seam_match + r.ms.seam_path, 0.0);
      if (std::string(name) == "s_seam") {
        EXPECT_TRUE(r.fit_up.checked) << r.fit_up.reason;
      }
    }
  }
}

TEST(NoAlloc, CounterSeesAllocations) {
  // The counter must be able to fail: a vector growth is seen.
  const std::size_t before = test::AllocationCount();
  std::vector<int> v(1000, 1);
  EXPECT_GT(test::AllocationCount(), before);
  EXPECT_EQ(v[999], 1);
}

}  // namespace
}  // namespace seamhead

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
