// The operator page's server (firmware/web): the snapshot a scan hands over, the scan as the page
// rebuilds it (byte for byte the files the head writes), and the HTTP API's rules — token, refusals
// with the state machine's reasons, size and connection caps, static files only from their folder.
// With SEAMHEAD_ALLOC_COUNTER the same file holds only the test that the scan thread allocates
// nothing while the server answers clients.
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <mutex>
#include <thread>
#include <vector>

#include "algo/core/thread_role.h"
#include "firmware/result/ply.h"
#include "firmware/result/result_json.h"
#include "firmware/service/head_service.h"
#include "firmware/targets/sim/sim_target.h"
#include "firmware/web/web_scan.h"
#include "firmware/web/web_server.h"
#include "firmware/web/web_snapshot.h"
#include "sim_fixtures.h"
// After Eigen: httplib pulls in <resolv.h>, whose `_res` macro breaks Eigen's headers.
#include <httplib.h>
#include <nlohmann/json.hpp>
#ifdef SEAMHEAD_ALLOC_COUNTER
#include "alloc_counter.h"
#endif

namespace seamhead::fw {
namespace {

using Json = nlohmann::json;
using namespace std::chrono_literals;

WebConfig TestConfig() {
  WebConfig c;
  c.bind = "127.0.0.1";
  c.port = 0;
  c.token = "test-token-123";
  c.www_dir = SEAMHEAD_SOURCE_DIR "/firmware/web/www";
  c.source = "sim:test";
  c.thread_nice = 0;
  return c;
}

// One simulated scan with every stage on, shared by the tests of this file.
struct Scanned {
  SimTarget target{2};
  ScanReport report;
  Status status;
  Scanned(const char* scene) {
    status = target.Configure(test::QuarterRig(), test::ReferenceScene(scene), ScanConfig{});
    if (status.ok()) status = target.engine().Scan(&report);
  }
};

httplib::Headers Token(const char* t = "test-token-123") { return {{"X-Seamhead-Token", t}}; }

#ifndef SEAMHEAD_ALLOC_COUNTER

Scanned& Fixture() {
  static Scanned s("fixture");
  return s;
}

TEST(WebSnapshot, TheReaderGetsTheLatestAndTheWriterNeverFillsTheReadersSlot) {
  SnapshotExchange x;
  ASSERT_TRUE(x.Configure(8, 4).ok());
  EXPECT_EQ(x.TakeLatest(), nullptr);
  ScanSnapshot* first = &x.back();
  first->report.scan_id = 1;
  x.Publish();
  const ScanSnapshot* r = x.TakeLatest();
  ASSERT_EQ(r, first);
  EXPECT_EQ(r->serial, 1u);
  EXPECT_EQ(x.TakeLatest(), nullptr) << "nothing new";
  // Three publishes while the reader holds slot `r`: none of them is written into it.
  for (std::uint32_t id = 2; id <= 4; ++id) {
    EXPECT_NE(&x.back(), r);
    x.back().report.scan_id = id;
    x.Publish();
  }
  const ScanSnapshot* latest = x.TakeLatest();
  ASSERT_NE(latest, nullptr);
  EXPECT_EQ(latest->report.scan_id, 4u) << "the newest wins";
  EXPECT_EQ(latest->serial, 4u);
  EXPECT_EQ(r->report.scan_id, 1u) << "the slot the reader held was not touched";
}

TEST(WebSnapshot, ASnapshotOfAnotherSizeIsRefused) {
  Scanned& s = Fixture();
  ASSERT_TRUE(s.status.ok()) << s.status.message();
  ScanSnapshot snap;
  ASSERT_TRUE(snap.Configure(64, 48).ok());
  const Status st = snap.CopyFrom(s.report, s.target.engine());
  EXPECT_EQ(st.code(), Code::kResourceExhausted);
  EXPECT_NE(std::string(st.message()).find("made for 64x48"), std::string::npos) << st.message();
  EXPECT_EQ(snap.serial, 0u);
}

TEST(WebScan, RebuildsTheHeadsFilesByteForByteFromTheSnapshot) {
  Scanned& s = Fixture();
  ASSERT_TRUE(s.status.ok()) << s.status.message();
  const ScanEngine& e = s.target.engine();
  SnapshotExchange x;
  ASSERT_TRUE(x.Configure(e.calibration().width, e.calibration().height).ok());
  ASSERT_TRUE(x.back().CopyFrom(s.report, e).ok());
  x.Publish();
  Result<std::shared_ptr<WebScan>> w = WebScan::Build(*x.TakeLatest(), "sim:test");
  ASSERT_TRUE(w.ok()) << w.status().message();
  const WebScan& web = **w;
  EXPECT_EQ(web.scan_id(), s.report.scan_id);
  ASSERT_GT(e.points().count, 1000);
  EXPECT_TRUE(*web.CloudPly() == PlyBytes(e.points())) << "cloud.ply differs from the pipeline's";
  Result<Bytes> mesh = web.MeshPly();
  ASSERT_TRUE(mesh.ok()) << mesh.status().message();
  EXPECT_TRUE(**mesh == MeshPlyBytes(e.pipeline().mesh())) << "mesh.ply differs from the pipeline's";
  EXPECT_EQ(*web.ResultJsonBytes(), ResultJson(s.report, e, "sim:test").dump(2) + "\n");
  EXPECT_GT(web.primitives().size(), 0u);

  // Decimated cloud: every 4th pixel of the points, in the documented layout.
  const Bytes cloud = web.CloudBin(4);
  ASSERT_GE(cloud->size(), 8u);
  EXPECT_EQ(cloud->substr(0, 4), "SHC1");
  std::uint32_t n = 0;
  std::memcpy(&n, cloud->data() + 4, 4);
  EXPECT_EQ(cloud->size(), (8 + 13 * std::size_t{n} + 3) / 4 * 4);
  EXPECT_GT(n, static_cast<std::uint32_t>(e.points().count / 16 / 2));
  EXPECT_LT(n, static_cast<std::uint32_t>(e.points().count / 16 * 2));

  // JPEG images; the overlay draws the model over the left image.
  for (auto image : {WebScan::Image2D::kLeft, WebScan::Image2D::kRight, WebScan::Image2D::kDisparity}) {
    Result<Bytes> j = web.Jpeg(image, 2, true);
    ASSERT_TRUE(j.ok()) << j.status().message();
    ASSERT_GT((*j)->size(), 1000u);
    EXPECT_EQ(static_cast<unsigned char>((**j)[0]), 0xFF);
    EXPECT_EQ(static_cast<unsigned char>((**j)[1]), 0xD8);
  }
  EXPECT_FALSE(web.Jpeg(WebScan::Image2D::kLeft, 3, false).ok());
  // Projection into the images: a measured point goes back to the pixel it was measured at.
  const PointBuffer& pts = e.points();
  for (int i = 0; i < pts.count; i += pts.count / 50) {
    const Eigen::Vector3d xyz(pts.xyz[3 * i], pts.xyz[3 * i + 1], pts.xyz[3 * i + 2]);
    const auto px = web.ProjectLeft(xyz);
    ASSERT_TRUE(px.has_value());
    EXPECT_NEAR(px->x(), pts.pixel[i] % web.width(), 0.01);
    EXPECT_NEAR(px->y(), pts.pixel[i] / web.width(), 0.01);
  }
}

// ---- HTTP ---------------------------------------------------------------------------------------

struct Server {
  std::mutex mu;
  std::vector<comms::Command> commands;
  comms::Refusal answer = comms::Refusal::kNone;
  std::unique_ptr<WebServer> web;
  explicit Server(WebConfig c = TestConfig(), bool publish = true) {
    web = std::make_unique<WebServer>(c, [this](const comms::Command& cmd) {
      std::lock_guard lock(mu);
      commands.push_back(cmd);
      comms::CommandOutcome o;
      o.seq = cmd.seq;
      o.code = cmd.code;
      o.source = comms::CommandSource::kHost;
      o.reason = answer;
      return o;
    });
    Scanned& s = Fixture();
    const ScanEngine& e = s.target.engine();
    EXPECT_TRUE(web->Configure(e.calibration().width, e.calibration().height).ok());
    EXPECT_TRUE(web->Start().ok());
    if (publish) Publish();
  }
  void Publish() {
    Scanned& s = Fixture();
    web->link().PublishScan(s.report, s.target.engine());
    // The builder thread picks it up within a few of its 20 ms rounds.
    httplib::Client c("127.0.0.1", web->port());
    for (int i = 0; i < 300; ++i) {
      auto r = c.Get("/api/status");
      if (r && Json::parse(r->body)["scan_id"].get<int>() != 0) return;
      std::this_thread::sleep_for(10ms);
    }
    ADD_FAILURE() << "the scan never showed on /api/status";
  }
  httplib::Client Client() { return httplib::Client("127.0.0.1", web->port()); }
};


TEST(WebServer, BeforeTheFirstScanViewsAre404AndTheStatusSaysBooting) {
  Server s(TestConfig(), false);
  auto c = s.Client();
  auto st = c.Get("/api/status");
  ASSERT_TRUE(st);
  EXPECT_EQ(st->status, 200);
  const Json j = Json::parse(st->body);
  EXPECT_TRUE(j["latest"].is_null());
  EXPECT_EQ(j["commands"], "token");
  for (const char* path : {"/api/result.json", "/api/image/left.jpg", "/api/cloud.bin", "/api/cloud.ply"}) {
    auto r = c.Get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 404) << path;
    EXPECT_NE(Json::parse(r->body)["error"].get<std::string>().find("no scan yet"), std::string::npos);
  }
}

TEST(WebServer, ServesTheLatestScanAndItsFiles) {
  Server s;
  auto c = s.Client();
  Scanned& f = Fixture();
  auto res = c.Get("/api/result.json");
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 200);
  EXPECT_EQ(res->get_header_value("X-Scan-Id"), std::to_string(f.report.scan_id));
  EXPECT_EQ(Json::parse(res->body)["scan_id"].get<std::uint32_t>(), f.report.scan_id);
  auto ply = c.Get("/api/cloud.ply");
  ASSERT_TRUE(ply);
  EXPECT_EQ(ply->body, PlyBytes(f.target.engine().points()));
  auto img = c.Get("/api/image/disparity.jpg?scale=4");
  ASSERT_TRUE(img);
  EXPECT_EQ(img->status, 200);
  EXPECT_EQ(img->get_header_value("Content-Type"), "image/jpeg");
  auto bad = c.Get("/api/image/left.jpg?scale=3");
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 400);
  auto page = c.Get("/");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 200);
  EXPECT_NE(page->body.find("<html"), std::string::npos);
  // Project a primitive's point and measure nothing silly: a click far from any corner is refused.
  auto m = c.Post("/api/measure", R"({"clicks": [[5, 5]]})", "application/json");
  ASSERT_TRUE(m);
  EXPECT_EQ(m->status, 200);
  const Json mj = Json::parse(m->body);
  EXPECT_FALSE(mj["points"][0]["ok"].get<bool>());
  EXPECT_FALSE(mj["points"][0]["error"].get<std::string>().empty());
}

TEST(WebServer, MalformedRequestsAreRefusedWithWhatWasWrong) {
  Server s;
  auto c = s.Client();
  struct Case {
    const char* body;
    const char* says;
  } cases[] = {{"not json", "clicks"},
               {R"({"clicks": []})", "1 to 3"},
               {R"({"clicks": [[1,2],[3,4],[5,6],[7,8]]})", "1 to 3"},
               {R"({"clicks": [[1]]})", "[x, y]"},
               {R"({"clicks": [[1, 2]], "search_radius": 99})", "search_radius"}};
  for (const Case& k : cases) {
    auto r = c.Post("/api/measure", k.body, "application/json");
    ASSERT_TRUE(r) << k.body;
    EXPECT_EQ(r->status, 400) << k.body;
    EXPECT_NE(r->body.find(k.says), std::string::npos) << k.body << " -> " << r->body;
  }
  auto p = c.Get("/api/project?xyz=1,2");
  ASSERT_TRUE(p);
  EXPECT_EQ(p->status, 400);
  // A body above max_request_bytes.
  auto big = c.Post("/api/measure", std::string(20000, ' '), "application/json");
  ASSERT_TRUE(big);
  EXPECT_EQ(big->status, 413);
}

TEST(WebServer, CommandsNeedTheTokenAndCarryTheStateMachinesRefusals) {
  Server s;
  auto c = s.Client();
  auto none = c.Post("/api/command", R"({"command": "trigger"})", "application/json");
  ASSERT_TRUE(none);
  EXPECT_EQ(none->status, 401);
  auto wrong = c.Post("/api/command", Token("wrong-token-1"), R"({"command": "trigger"})", "application/json");
  ASSERT_TRUE(wrong);
  EXPECT_EQ(wrong->status, 401);
  {
    std::lock_guard lock(s.mu);
    EXPECT_TRUE(s.commands.empty()) << "a command without the token reached the state machine";
  }
  auto ok = c.Post("/api/command", Token(), R"({"command": "trigger"})", "application/json");
  ASSERT_TRUE(ok);
  EXPECT_EQ(ok->status, 200) << ok->body;
  EXPECT_TRUE(Json::parse(ok->body)["accepted"].get<bool>());
  auto bearer = c.Post("/api/command", {{"Authorization", "Bearer test-token-123"}},
                       R"({"command": "job", "job_id": 5, "near_mm": 540, "far_mm": 660})", "application/json");
  ASSERT_TRUE(bearer);
  EXPECT_EQ(bearer->status, 200) << bearer->body;
  {
    std::lock_guard lock(s.mu);
    ASSERT_EQ(s.commands.size(), 2u);
    EXPECT_EQ(s.commands[0].code, comms::CommandCode::kTrigger);
    EXPECT_EQ(s.commands[1].code, comms::CommandCode::kSelectJob);
    EXPECT_EQ(s.commands[1].arg, 5);
    EXPECT_FLOAT_EQ(s.commands[1].near_mm, 540);
    EXPECT_FLOAT_EQ(s.commands[1].far_mm, 660);
    s.answer = comms::Refusal::kNotInControl;
  }
  auto refused = c.Post("/api/command", Token(), R"({"command": "ack"})", "application/json");
  ASSERT_TRUE(refused);
  EXPECT_EQ(refused->status, 409);
  const Json rj = Json::parse(refused->body);
  EXPECT_FALSE(rj["accepted"].get<bool>());
  EXPECT_EQ(rj["reason_code"], 2);
  EXPECT_EQ(rj["reason"], comms::RefusalName(comms::Refusal::kNotInControl));
  for (const char* body : {R"({"command": "dance"})", R"({"command": "job"})", R"({"command": "job", "job_id": -1})",
                           R"({"command": "job", "job_id": 1, "near_mm": "x"})", "[1]"}) {
    auto r = c.Post("/api/command", Token(), body, "application/json");
    ASSERT_TRUE(r) << body;
    EXPECT_EQ(r->status, 400) << body << " -> " << r->body;
  }
}

TEST(WebServer, WithoutATokenCommandsAreOff) {
  WebConfig cfg = TestConfig();
  cfg.token.clear();
  Server s(cfg, false);
  auto c = s.Client();
  auto r = c.Post("/api/command", Token(), R"({"command": "trigger"})", "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 403);
  EXPECT_EQ(Json::parse(c.Get("/api/status")->body)["commands"], "off");
  std::lock_guard lock(s.mu);
  EXPECT_TRUE(s.commands.empty());
}

// A raw request (the path exactly as written, no client normalization).
std::string RawGet(int port, const std::string& path) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    close(fd);
    return "";
  }
  const std::string req = "GET " + path + " HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n";
  (void)!write(fd, req.data(), req.size());
  std::string out;
  char buf[4096];
  for (ssize_t n; (n = read(fd, buf, sizeof buf)) > 0;) out.append(buf, static_cast<std::size_t>(n));
  close(fd);
  return out;
}

TEST(WebServer, StaticFilesComeOnlyFromTheirFolder) {
  Server s(TestConfig(), false);
  for (const char* path : {"/../../../../etc/passwd", "/vendor/three/../../../../../etc/passwd",
                           "/%2e%2e/%2e%2e/%2e%2e/etc/passwd", "/..%2f..%2f..%2fetc/passwd", "//etc/passwd"}) {
    const std::string r = RawGet(s.web->port(), path);
    ASSERT_FALSE(r.empty()) << path;
    EXPECT_EQ(r.find("root:"), std::string::npos) << path << " served a file outside the folders";
    EXPECT_TRUE(r.rfind("HTTP/1.1 404", 0) == 0 || r.rfind("HTTP/1.1 400", 0) == 0) << path << ": " << r.substr(0, 40);
  }
  EXPECT_EQ(RawGet(s.web->port(), "/index.html").rfind("HTTP/1.1 200", 0), 0u);
}

TEST(WebServer, ConnectionsBeyondTheCapAre503) {
  WebConfig cfg = TestConfig();
  cfg.max_connections = 2;
  Server s(cfg, false);
  // Two clients hold both connection slots (keep-alive) ...
  httplib::Client a("127.0.0.1", s.web->port()), b("127.0.0.1", s.web->port());
  a.set_keep_alive(true);
  b.set_keep_alive(true);
  ASSERT_EQ(a.Get("/api/status")->status, 200);
  ASSERT_EQ(b.Get("/api/status")->status, 200);
  // ... the third is answered 503 and closed.
  httplib::Client c("127.0.0.1", s.web->port());
  auto r = c.Get("/api/status");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 503);
  EXPECT_NE(r->body.find("max_connections"), std::string::npos);
  EXPECT_GE(s.web->connections_refused(), 1u);
  // When a slot frees (the keep-alive connection idles out after 2 s), clients are served again.
  a.stop();
  b.stop();
  std::this_thread::sleep_for(2500ms);
  auto later = c.Get("/api/status");
  ASSERT_TRUE(later);
  EXPECT_EQ(later->status, 200);
}

#endif

class Target final : public ScanTarget {
 public:
  Status Configure(const ScanConfig& scan) override {
    return target_.Configure(test::QuarterRig(), test::ReferenceScene("fixture"), scan);
  }
  ScanEngine& engine() override { return target_.engine(); }

 private:
  SimTarget target_{2};
};

// The simulated head's service with the page as one of its links, as seamhead-head wires them.
struct ServedHead {
  Target target;
  HeadService service;
  WebServer web;
  ServedHead(comms::CommandSource control, const ScanConfig& scan)
      : service(target, ServiceConfig{.control = control}, {Job{0, "job", scan}}),
        web(TestConfig(), [this](const comms::Command& c) { return service.Submit(comms::CommandSource::kHost, c); }) {}
  // The service first (it configures the engine, which gives the image size), then the page.
  void Start() {
    ASSERT_TRUE(service.Start(0).ok());
    const ScanEngine& e = target.engine();
    ASSERT_TRUE(web.Configure(e.calibration().width, e.calibration().height).ok());
    ASSERT_TRUE(service.AddLink(&web.link()).ok());
    ASSERT_TRUE(web.Start().ok());
  }
  ~ServedHead() {
    service.Stop();
    web.Stop();
  }
};

#ifndef SEAMHEAD_ALLOC_COUNTER

// The page's commands go to the real state machine: while the PLC holds control they are refused with
// that reason; with control local the page triggers a scan and the page then shows it.
TEST(WebServer, ThePagesCommandsGoToTheStateMachineWithItsRefusals) {
  for (const comms::CommandSource control : {comms::CommandSource::kModbus, comms::CommandSource::kHost}) {
    ScanConfig quick;
    quick.seams_enabled = false;
    ServedHead head(control, quick);
    ASSERT_NO_FATAL_FAILURE(head.Start());
    HeadService& service = head.service;
    httplib::Client c("127.0.0.1", head.web.port());
    auto r = c.Post("/api/command", Token(), R"({"command": "trigger"})", "application/json");
    ASSERT_TRUE(r);
    if (control == comms::CommandSource::kModbus) {
      EXPECT_EQ(r->status, 409) << r->body;
      EXPECT_EQ(Json::parse(r->body)["reason_code"], 2);
      EXPECT_EQ(service.status().scans_completed, 0u);
      auto st = Json::parse(c.Get("/api/status")->body);
      EXPECT_EQ(st["control"], "Modbus");
      EXPECT_EQ(st["last_outcome"]["reason_code"], 2);
    } else {
      EXPECT_EQ(r->status, 200) << r->body;
      bool shown = false;
      for (int i = 0; i < 1000 && !shown; ++i) {
        std::this_thread::sleep_for(10ms);
        auto st = Json::parse(c.Get("/api/status")->body);
        shown = st["scan_id"].get<int>() == 1 && st["state"] == "result ready";
      }
      EXPECT_TRUE(shown) << "the triggered scan never showed on the page";
      // Abort with nothing to abort: the state machine's reason.
      auto a = c.Post("/api/command", Token(), R"({"command": "abort"})", "application/json");
      ASSERT_TRUE(a);
      EXPECT_EQ(a->status, 409);
      EXPECT_EQ(Json::parse(a->body)["reason_code"], static_cast<int>(comms::Refusal::kNothingToAbort));
    }
  }
}

#else  // SEAMHEAD_ALLOC_COUNTER

TEST(WebNoAlloc, TheScanThreadAllocatesNothingWhileTheServerAnswersClients) {
  ServedHead head(comms::CommandSource::kHost, ScanConfig{});  // every stage on
  ASSERT_NO_FATAL_FAILURE(head.Start());
  HeadService& service = head.service;
  WebServer& web = head.web;

  // Three clients, as three operators' pages: status, images, result, cloud every 50 ms.
  std::atomic<bool> stop{false};
  std::atomic<int> answered{0}, failed{0};
  std::vector<std::thread> clients;
  for (int k = 0; k < 3; ++k)
    clients.emplace_back([&] {
      SetCurrentThreadRole(ThreadRole::kService);
      httplib::Client c("127.0.0.1", web.port());
      while (!stop.load()) {
        for (const char* p : {"/api/status", "/api/image/left.jpg", "/api/image/disparity.jpg", "/api/result.json",
                              "/api/cloud.bin"}) {
          auto r = c.Get(p);
          if (r && (r->status == 200 || r->status == 404)) ++answered;
          else ++failed;
        }
        std::this_thread::sleep_for(50ms);
      }
    });
  // Triggers through the page's own command, as the operator would. This thread's client allocates:
  // it is not counted (only the service's scan and control threads are).
  SetCurrentThreadRole(ThreadRole::kService);
  httplib::Client cmd("127.0.0.1", web.port());
  auto scan = [&] {
    const std::uint32_t before = service.status().scans_completed;
    auto r = cmd.Post("/api/command", Token(), R"({"command": "trigger"})", "application/json");
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 200) << r->body;
    for (int i = 0; i < 4000 && service.status().scans_completed == before; ++i) std::this_thread::sleep_for(5ms);
    ASSERT_EQ(service.status().scans_completed, before + 1);
  };
  scan();  // warm-up
  const std::size_t before = test::AllocationCount();
  for (int i = 0; i < 3; ++i) scan();
  const std::size_t allocations = test::AllocationCount() - before;
  std::this_thread::sleep_for(300ms);
  stop.store(true);
  for (std::thread& t : clients) t.join();
  service.Stop();
  web.Stop();
  EXPECT_EQ(allocations, 0u) << "allocations by the service's scan and control threads while clients were served";
  EXPECT_EQ(web.scans_received(), 4u);
  EXPECT_EQ(web.scans_dropped(), 0u);
  EXPECT_GT(answered.load(), 30);
  EXPECT_EQ(failed.load(), 0);
}

#endif

}  // namespace
}  // namespace seamhead::fw
