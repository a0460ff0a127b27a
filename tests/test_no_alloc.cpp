// Proves the scan path allocates nothing: several full scans of the default
// rig in one process, counting every heap allocation after the first.
#include <gtest/gtest.h>

#include "alloc_counter.h"
#include "firmware/config_files.h"
#include "firmware/sim_system.h"

namespace seamhead {
namespace {

const std::string kSrc = SEAMHEAD_SOURCE_DIR;

TEST(NoAlloc, ScansAfterTheFirstAllocateNothing) {
  auto rig = fw::LoadRig(kSrc + "/config/rig.yaml");
  ASSERT_TRUE(rig.ok()) << rig.status().message();
  auto scene = fw::LoadScene(kSrc + "/config/scenes/box.yaml");
  ASSERT_TRUE(scene.ok()) << scene.status().message();
  auto config = fw::LoadScanConfig(kSrc + "/config/scan.yaml");
  ASSERT_TRUE(config.ok()) << config.status().message();
  auto sys = std::make_unique<fw::SimSystem>();
  ASSERT_TRUE(sys->Configure(*rig, *scene, *config).ok());

  fw::ScanReport first;
  ASSERT_TRUE(sys->engine().Scan(&first).ok());
  ASSERT_GT(first.valid_points, 100000);

  for (int i = 0; i < 3; ++i) {
    fw::ScanReport r;
    const std::size_t before = test::AllocationCount();
    const Status s = sys->engine().Scan(&r);
    const std::size_t after = test::AllocationCount();
    ASSERT_TRUE(s.ok()) << s.message();
    EXPECT_EQ(after - before, 0u) << "scan " << r.scan_id << " allocated " << (after - before) << " times";
    EXPECT_NEAR(r.valid_points, first.valid_points, first.valid_points / 100) << "only the noise differs";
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
