#include "firmware/web/web_server.h"

#include <pthread.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <mutex>
#include <thread>
#include <vector>

#include <httplib.h>

#include <nlohmann/json.hpp>

#include "algo/core/thread_role.h"
#include "firmware/service/head_service.h"
#include "firmware/service/log.h"
#include "firmware/web/web_scan.h"
#include "firmware/web/web_snapshot.h"

namespace seamhead::fw {

namespace {

// `name` shows in top -H and /proc/<pid>/task/*/comm (at most 15 characters).
void ServiceThread(int nice, const char* name) {
  SetCurrentThreadRole(ThreadRole::kService);
  (void)pthread_setname_np(pthread_self(), name);
  if (nice > 0) (void)setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), nice);
}

thread_local bool t_overflow = false;  // this thread answers connections beyond the cap with 503

// httplib's task queue with a cap: `workers` connections are served at once, by threads made at
// start; a connection beyond them goes to one overflow thread, which answers its request with 503
// and closes it.
class CappedQueue final : public httplib::TaskQueue {
 public:
  CappedQueue(int workers, int nice, std::atomic<std::uint64_t>* refused) : refused_(refused) {
    for (int i = 0; i < workers; ++i)
      threads_.emplace_back([this, nice] {
        ServiceThread(nice, "web-http");
        Run(&queue_, false);
      });
    overflow_thread_ = std::thread([this, nice] {
      ServiceThread(nice, "web-overflow");
      t_overflow = true;
      Run(&overflow_, true);
    });
    workers_ = workers;
  }
  ~CappedQueue() override { shutdown(); }

  void enqueue(std::function<void()> fn) override {
    bool overflow;
    {
      std::lock_guard lock(mu_);
      overflow = busy_ + static_cast<int>(queue_.size()) >= workers_;
      if (overflow) {
        refused_->fetch_add(1);
        overflow_.push_back(std::move(fn));
      } else {
        queue_.push_back(std::move(fn));
      }
    }
    // One thread wakes for one connection (not all of them: on this VM every wake-up is a costly syscall).
    (overflow ? overflow_cv_ : cv_).notify_one();
  }

  void shutdown() override {
    {
      std::lock_guard lock(mu_);
      if (stopping_) return;
      stopping_ = true;
    }
    cv_.notify_all();
    overflow_cv_.notify_all();
    for (std::thread& t : threads_) t.join();
    overflow_thread_.join();
  }

 private:
  void Run(std::deque<std::function<void()>>* q, bool overflow) {
    for (;;) {
      std::function<void()> fn;
      {
        std::unique_lock lock(mu_);
        (overflow ? overflow_cv_ : cv_).wait(lock, [&] { return stopping_ || !q->empty(); });
        if (q->empty()) return;  // stopping, nothing left
        fn = std::move(q->front());
        q->pop_front();
        if (!overflow) ++busy_;
      }
      fn();  // serves the connection (keep-alive: until it is idle) and closes it
      if (!overflow) {
        std::lock_guard lock(mu_);
        --busy_;
      }
    }
  }

  std::mutex mu_;
  std::condition_variable cv_, overflow_cv_;
  std::deque<std::function<void()>> queue_, overflow_;
  std::vector<std::thread> threads_;
  std::thread overflow_thread_;
  int workers_ = 0, busy_ = 0;
  bool stopping_ = false;
  std::atomic<std::uint64_t>* refused_;
};

Json Vec(const Eigen::Vector3d& v) { return Json::array({v.x(), v.y(), v.z()}); }
Json Vec2(const Eigen::Vector2d& v) { return Json::array({v.x(), v.y()}); }
Json Mat3(const Eigen::Matrix3d& m) {
  return Json::array({Json::array({m(0, 0), m(0, 1), m(0, 2)}), Json::array({m(1, 0), m(1, 1), m(1, 2)}),
                      Json::array({m(2, 0), m(2, 1), m(2, 2)})});
}

void SendJson(httplib::Response& res, int status, const Json& j) {
  res.status = status;
  res.set_content(j.dump() + "\n", "application/json");
}
void SendError(httplib::Response& res, int status, const std::string& message) {
  SendJson(res, status, Json{{"error", message}});
}

// Constant-time comparison of the token (the length is not secret).
bool SameToken(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (std::size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

int QueryInt(const httplib::Request& req, const char* key, int fallback, bool* ok) {
  if (!req.has_param(key)) return fallback;
  const std::string v = req.get_param_value(key);
  char* end = nullptr;
  const long n = std::strtol(v.c_str(), &end, 10);
  if (v.empty() || *end != '\0' || n < -1000000 || n > 1000000) {
    *ok = false;
    return fallback;
  }
  return static_cast<int>(n);
}

Json PointJson(const StereoCorner& s, const MeasuredPoint& p) {
  return Json{{"ok", true},
              {"method", s.left.method == Corner::Method::kEdgeLines ? "edge lines" : "Förstner"},
              {"left_px", Vec2(s.left.position_px)},
              {"right_px", Vec2(s.right.position_px)},
              {"disparity_px", s.disparity_px},
              {"sigma_disparity_px", s.sigma_disparity_px},
              {"ncc", s.ncc},
              {"position_mm", Vec(p.position_mm)},
              {"sigma_mm", p.sigma_mm},
              {"covariance_mm2", Mat3(p.covariance_mm2)}};
}

}  // namespace

// ---------------------------------------------------------------------------------------------------

struct WebServer::Impl final : ControllerLink {
  WebConfig config;
  SubmitFn submit;
  SnapshotExchange exchange;
  std::atomic<std::uint64_t> received{0}, dropped{0}, refused{0};
  std::atomic<std::uint16_t> seq{0};

  mutable std::mutex status_mu;
  comms::HeadStatus status;
  bool has_status = false;

  mutable std::mutex scan_mu;
  std::shared_ptr<const WebScan> scan;  // the latest, built by the builder thread

  std::mutex measure_mu;  // the measurer's buffers
  CornerMeasurer measurer;
  std::uint32_t corners_scan = 0;
  Json corners_json;

  httplib::Server http;
  std::thread listener, builder;
  std::atomic<bool> stop{false};
  bool started = false;
  int bound_port = 0;

  // ControllerLink: the service's side.
  comms::CommandSource source() const override { return comms::CommandSource::kHost; }
  const char* name() const override { return "web"; }
  bool TakeCommand(comms::Command*) override { return false; }  // the page submits directly
  void Answer(const comms::CommandOutcome&) override {}
  void SetStatus(const comms::HeadStatus& s) override {
    std::lock_guard lock(status_mu);
    status = s;
    has_status = true;
  }
  void Publish(const comms::ResultData&) override {}
  void PublishScan(const ScanReport& report, const ScanEngine& engine) override {
    if (!exchange.configured()) return;
    if (exchange.back().CopyFrom(report, engine).ok()) {
      exchange.Publish();
      received.fetch_add(1);
    } else {
      dropped.fetch_add(1);
    }
  }

  std::shared_ptr<const WebScan> Latest() const {
    std::lock_guard lock(scan_mu);
    return scan;
  }

  void BuildLoop() {
    ServiceThread(config.thread_nice, "web-build");
    while (!stop.load()) {
      if (const ScanSnapshot* s = exchange.TakeLatest()) {
        Result<std::shared_ptr<WebScan>> w = WebScan::Build(*s, config.source);
        if (w.ok()) {
          std::lock_guard lock(scan_mu);
          scan = std::move(*w);
        } else {
          Log(LogPriority::kWarning, "web: scan %u not shown: %s", s->report.scan_id, w.status().message());
        }
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }

  Json StatusJson() const {
    comms::HeadStatus st;
    bool have;
    {
      std::lock_guard lock(status_mu);
      st = status;
      have = has_status;
    }
    const std::shared_ptr<const WebScan> w = Latest();
    Json j;
    j["state"] = have ? comms::HeadStateName(st.state) : "booting";
    j["state_code"] = static_cast<int>(st.state);
    j["ready"] = st.ready;
    j["busy"] = st.state == comms::HeadState::kCapturing || st.state == comms::HeadState::kProcessing;
    j["exposure_done"] = st.exposure_done;
    j["fault"] = st.fault;
    j["fault_code"] = st.error_code;
    j["fault_name"] = comms::FaultCodeName(static_cast<comms::FaultCode>(st.error_code));
    j["fault_count"] = st.fault_count;
    j["control"] = comms::CommandSourceName(st.command_source);
    j["commands"] = config.token.empty() ? "off" : "token";
    j["job_id"] = st.job_id;
    j["scan_id"] = w ? w->scan_id() : 0;
    j["heartbeat"] = st.heartbeat;
    j["scans_completed"] = st.scans_completed;
    j["scans_failed"] = st.scans_failed;
    j["scans_aborted"] = st.scans_aborted;
    j["watchdog_trips"] = st.watchdog_trips;
    j["last_outcome"] = {{"seq", st.outcome.seq},
                         {"command", comms::CommandCodeName(st.outcome.code)},
                         {"source", comms::CommandSourceName(st.outcome.source)},
                         {"accepted", st.outcome.reason == comms::Refusal::kNone},
                         {"reason_code", static_cast<int>(st.outcome.reason)},
                         {"reason", comms::RefusalName(st.outcome.reason)},
                         {"count", st.outcome.count}};
    if (!w) {
      j["latest"] = nullptr;
    } else {
      const ScanReport& r = w->report();
      j["latest"] = {{"scan_id", r.scan_id},
                     {"valid_points", r.valid_points},
                     {"frames", r.frames},
                     {"timings_ms", TimingsJson(r.ms)},
                     {"image_size", {w->width(), w->height()}},
                     {"primitives", w->primitives().size()},
                     {"seams", w->seam_count()}};
    }
    j["web"] = {{"scans_received", received.load()}, {"connections_refused", refused.load()}};
    return j;
  }

  // Answers that need a scan: 404 before the first.
  std::shared_ptr<const WebScan> NeedScan(httplib::Response& res) const {
    std::shared_ptr<const WebScan> w = Latest();
    if (!w) SendError(res, 404, "no scan yet: trigger one (or wait for the controller)");
    else res.set_header("X-Scan-Id", std::to_string(w->scan_id()));
    return w;
  }

  // ?step= of the cloud and the mesh (1..16, default web.cloud_step); 0 after answering 400.
  int Step(const httplib::Request& req, httplib::Response& res, const char* what) const {
    bool ok = true;
    const int step = QueryInt(req, "step", config.cloud_step, &ok);
    if (ok && step >= 1 && step <= 16) return step;
    SendError(res, 400, std::string(what) + ": step must be 1..16");
    return 0;
  }

  static void SendBytes(httplib::Response& res, const Bytes& b, const char* type) {
    res.set_content_provider(b->size(), type, [b](std::size_t offset, std::size_t length, httplib::DataSink& sink) {
      const std::size_t n = std::min(length, b->size() - offset);
      return sink.write(b->data() + offset, n);
    });
  }

  Json MeasureClicks(const WebScan& w, const Json& clicks, int radius) {
    Json points = Json::array();
    std::vector<MeasuredPoint> good;
    std::lock_guard lock(measure_mu);
    for (const Json& c : clicks) {
      const Eigen::Vector2d click(c[0].get<double>(), c[1].get<double>());
      Result<MeasuredCorner> m = measurer.Measure(w.left(), w.right(), click, radius, w.min_disparity(),
                                                  w.max_disparity(), w.rectification().Q, w.robot_from_rect());
      if (!m.ok()) {
        points.push_back({{"ok", false}, {"click_px", Vec2(click)}, {"error", m.status().message()}});
        continue;
      }
      Json p = PointJson(m->stereo, m->point);
      p["click_px"] = Vec2(click);
      points.push_back(p);
      good.push_back(m->point);
    }
    Json j;
    j["scan_id"] = w.scan_id();
    j["points"] = points;
    if (good.size() >= 2) {
      const Distance3D d = CornerMeasurer::Distance(good[0], good[1]);
      j["distance_mm"] = {{"value", d.distance_mm}, {"sigma_mm", d.sigma_mm}};
    }
    if (good.size() >= 3) {
      Result<Plane3D> pl = CornerMeasurer::PlaneFrom3(good[0], good[1], good[2]);
      if (pl.ok())
        j["plane"] = {{"normal", Vec(pl->normal)}, {"offset_mm", pl->offset_mm}, {"sigma_offset_mm", pl->sigma_offset_mm}};
      else
        j["plane"] = {{"error", pl.status().message()}};
    }
    return j;
  }

  Json ProposedCorners(const WebScan& w) {
    std::lock_guard lock(measure_mu);
    if (corners_scan == w.scan_id() && !corners_json.is_null()) return corners_json;
    std::vector<StereoCorner> found(64);
    Json list = Json::array();
    Result<int> n = measurer.ProposeCorners(w.left(), w.right(), w.min_disparity(), w.max_disparity(), found);
    if (!n.ok()) return Json{{"scan_id", w.scan_id()}, {"corners", list}, {"error", n.status().message()}};
    for (int i = 0; i < *n; ++i) {
      const StereoCorner& s = found[static_cast<std::size_t>(i)];
      Result<MeasuredPoint> p = CornerMeasurer::Triangulate(w.rectification().Q, w.robot_from_rect(), s.rect_px.x(),
                                                            s.rect_px.y(), s.disparity_px, s.sigma_disparity_px,
                                                            s.sigma_xy_px);
      if (p.ok()) list.push_back(PointJson(s, *p));
    }
    corners_scan = w.scan_id();
    corners_json = Json{{"scan_id", w.scan_id()}, {"corners", list}};
    return corners_json;
  }

  void Command(const httplib::Request& req, httplib::Response& res) {
    if (config.token.empty()) return SendError(res, 403, "commands from the page are off (web.token is empty)");
    std::string token = req.get_header_value("X-Seamhead-Token");
    const std::string auth = req.get_header_value("Authorization");
    if (token.empty() && auth.rfind("Bearer ", 0) == 0) token = auth.substr(7);
    if (!SameToken(token, config.token)) {
      Log(LogPriority::kNotice, "web: command from %s refused: %s token", req.remote_addr.c_str(),
          token.empty() ? "no" : "wrong");
      return SendError(res, 401, "command refused: missing or wrong token");
    }
    Json body = Json::parse(req.body, nullptr, false);
    if (body.is_discarded() || !body.is_object())
      return SendError(res, 400, "command: the body is not a JSON object");
    if (!body.contains("command") || !body["command"].is_string())
      return SendError(res, 400, "command: \"command\" (trigger, abort, ack, job) is missing");
    const std::string what = body["command"];
    comms::Command c;
    if (what == "trigger") c.code = comms::CommandCode::kTrigger;
    else if (what == "abort") c.code = comms::CommandCode::kAbort;
    else if (what == "ack") c.code = comms::CommandCode::kAckFault;
    else if (what == "job") c.code = comms::CommandCode::kSelectJob;
    else return SendError(res, 400, "command: unknown command \"" + what + "\" (trigger, abort, ack, job)");
    if (c.code == comms::CommandCode::kSelectJob) {
      if (!body.contains("job_id") || !body["job_id"].is_number_integer() || body["job_id"].get<long>() < 0 ||
          body["job_id"].get<long>() > 65535)
        return SendError(res, 400, "command job: \"job_id\" must be an integer 0..65535");
      c.arg = static_cast<std::uint16_t>(body["job_id"].get<long>());
      for (const char* k : {"near_mm", "far_mm"})
        if (body.contains(k) && (!body[k].is_number() || body[k].get<double>() < 0 || body[k].get<double>() > 1e5))
          return SendError(res, 400, std::string("command job: \"") + k + "\" must be a distance in mm (0: the job's)");
      c.near_mm = body.value("near_mm", 0.0f);
      c.far_mm = body.value("far_mm", 0.0f);
    }
    c.seq = static_cast<std::uint16_t>(seq.fetch_add(1) + 1);
    const comms::CommandOutcome o = submit(c);
    const bool accepted = o.reason == comms::Refusal::kNone;
    SendJson(res, accepted ? 200 : 409,
             Json{{"accepted", accepted},
                  {"seq", c.seq},
                  {"command", comms::CommandCodeName(c.code)},
                  {"source", comms::CommandSourceName(comms::CommandSource::kHost)},
                  {"reason_code", static_cast<int>(o.reason)},
                  {"reason", comms::RefusalName(o.reason)}});
  }

  void Routes() {
    http.set_pre_routing_handler([](const httplib::Request& req, httplib::Response& res) {
      if (req.path.rfind("/api/", 0) == 0) res.set_header("Cache-Control", "no-store");
      if (!t_overflow) return httplib::Server::HandlerResponse::Unhandled;
      res.set_header("Connection", "close");
      SendError(res, 503, "too many connections (web.max_connections): try again");
      return httplib::Server::HandlerResponse::Handled;
    });
    http.Get("/api/status", [this](const httplib::Request&, httplib::Response& res) { SendJson(res, 200, StatusJson()); });
    http.Get("/api/result.json", [this](const httplib::Request&, httplib::Response& res) {
      if (auto w = NeedScan(res)) SendBytes(res, w->ResultJsonBytes(), "application/json");
    });
    http.Get(R"(/api/image/(left|right|disparity)\.jpg)", [this](const httplib::Request& req, httplib::Response& res) {
      auto w = NeedScan(res);
      if (!w) return;
      bool ok = true;
      const int scale = QueryInt(req, "scale", config.image_scale, &ok);
      const int overlay = QueryInt(req, "overlay", 1, &ok);
      if (!ok || (scale != 1 && scale != 2 && scale != 4))
        return SendError(res, 400, "image: scale must be 1, 2 or 4, overlay 0 or 1");
      const std::string which = req.matches[1];
      const WebScan::Image2D image = which == "left"    ? WebScan::Image2D::kLeft
                                     : which == "right" ? WebScan::Image2D::kRight
                                                        : WebScan::Image2D::kDisparity;
      Result<Bytes> b = w->Jpeg(image, scale, overlay != 0);
      if (!b.ok()) return SendError(res, 500, b.status().message());
      SendBytes(res, *b, "image/jpeg");
    });
    http.Get("/api/cloud.bin", [this](const httplib::Request& req, httplib::Response& res) {
      auto w = NeedScan(res);
      if (!w) return;
      const int step = Step(req, res, "cloud.bin");
      if (step == 0) return;
      SendBytes(res, w->CloudBin(step), "application/octet-stream");
    });
    http.Get("/api/mesh.bin", [this](const httplib::Request& req, httplib::Response& res) {
      auto w = NeedScan(res);
      if (!w) return;
      const int step = Step(req, res, "mesh.bin");
      if (step == 0) return;
      Result<Bytes> b = w->MeshBin(step);
      if (!b.ok()) return SendError(res, 404, b.status().message());
      SendBytes(res, *b, "application/octet-stream");
    });
    http.Get("/api/cloud.ply", [this](const httplib::Request&, httplib::Response& res) {
      auto w = NeedScan(res);
      if (!w) return;
      res.set_header("Content-Disposition", "attachment; filename=\"cloud.ply\"");
      SendBytes(res, w->CloudPly(), "application/octet-stream");
    });
    http.Get("/api/mesh.ply", [this](const httplib::Request&, httplib::Response& res) {
      auto w = NeedScan(res);
      if (!w) return;
      Result<Bytes> b = w->MeshPly();
      if (!b.ok()) return SendError(res, 404, b.status().message());
      res.set_header("Content-Disposition", "attachment; filename=\"mesh.ply\"");
      SendBytes(res, *b, "application/octet-stream");
    });
    http.Get("/api/project", [this](const httplib::Request& req, httplib::Response& res) {
      auto w = NeedScan(res);
      if (!w) return;
      double x, y, z;
      char tail;
      if (!req.has_param("xyz") ||
          std::sscanf(req.get_param_value("xyz").c_str(), "%lf,%lf,%lf%c", &x, &y, &z, &tail) != 3)
        return SendError(res, 400, "project: give xyz=x,y,z (mm, robot frame)");
      const Eigen::Vector3d p(x, y, z);
      const auto l = w->ProjectLeft(p), r = w->ProjectRight(p);
      if (!l || !r) return SendError(res, 400, "project: the point is behind the head");
      SendJson(res, 200, Json{{"scan_id", w->scan_id()}, {"left_px", Vec2(*l)}, {"right_px", Vec2(*r)}});
    });
    http.Post("/api/measure", [this](const httplib::Request& req, httplib::Response& res) {
      auto w = NeedScan(res);
      if (!w) return;
      Json body = Json::parse(req.body, nullptr, false);
      if (body.is_discarded() || !body.is_object() || !body.contains("clicks") || !body["clicks"].is_array())
        return SendError(res, 400, "measure: the body must be {\"clicks\": [[x, y], ...]}");
      const Json& clicks = body["clicks"];
      if (clicks.empty() || clicks.size() > 3) return SendError(res, 400, "measure: give 1 to 3 clicks");
      for (const Json& c : clicks)
        if (!c.is_array() || c.size() != 2 || !c[0].is_number() || !c[1].is_number() ||
            !std::isfinite(c[0].get<double>()) || !std::isfinite(c[1].get<double>()))
          return SendError(res, 400, "measure: a click is [x, y] in pixels of the rectified left image");
      int radius = 8;
      if (body.contains("search_radius")) {
        if (!body["search_radius"].is_number_integer()) return SendError(res, 400, "measure: search_radius 2..30 px");
        radius = body["search_radius"].get<int>();
      }
      if (radius < 2 || radius > 30) return SendError(res, 400, "measure: search_radius 2..30 px");
      SendJson(res, 200, MeasureClicks(*w, clicks, radius));
    });
    http.Get("/api/corners", [this](const httplib::Request&, httplib::Response& res) {
      if (auto w = NeedScan(res)) SendJson(res, 200, ProposedCorners(*w));
    });
    http.Post("/api/command", [this](const httplib::Request& req, httplib::Response& res) { Command(req, res); });
    http.set_error_handler([](const httplib::Request& req, httplib::Response& res) {
      if (res.body.empty()) {
        if (res.status == 404) SendError(res, 404, "not found: " + req.path);
        else if (res.status == 413) SendError(res, 413, "request body too large (web.max_request_bytes)");
        else SendError(res, res.status, "refused");
      }
    });
    http.set_exception_handler([](const httplib::Request& req, httplib::Response& res, std::exception_ptr ep) {
      std::string what = "internal error";
      try {
        if (ep) std::rethrow_exception(ep);
      } catch (const std::exception& e) {
        what = e.what();
      } catch (...) {
      }
      Log(LogPriority::kErr, "web: %s %s: %s", req.method.c_str(), req.path.c_str(), what.c_str());
      SendError(res, 500, "internal error: " + what);
    });
  }
};

// ---------------------------------------------------------------------------------------------------

Status ValidateWebConfig(const WebConfig& c) {
  if (c.port < 0 || c.port > 65535) return Status::Error(Code::kOutOfRange, "web.port = %d not in 0..65535", c.port);
  if (c.max_connections < 1 || c.max_connections > 256)
    return Status::Error(Code::kOutOfRange, "web.max_connections = %d not in 1..256", c.max_connections);
  if (c.max_request_bytes < 256 || c.max_request_bytes > (1 << 20))
    return Status::Error(Code::kOutOfRange, "web.max_request_bytes = %d not in 256..1048576", c.max_request_bytes);
  if (c.image_scale != 1 && c.image_scale != 2 && c.image_scale != 4)
    return Status::Error(Code::kOutOfRange, "web.image_scale = %d: give 1, 2 or 4", c.image_scale);
  if (c.cloud_step < 1 || c.cloud_step > 16)
    return Status::Error(Code::kOutOfRange, "web.cloud_step = %d not in 1..16", c.cloud_step);
  if (c.thread_nice < 0 || c.thread_nice > 19)
    return Status::Error(Code::kOutOfRange, "web.thread_nice = %d not in 0..19", c.thread_nice);
  std::error_code ec;
  if (c.www_dir.empty() || !std::filesystem::is_directory(c.www_dir, ec))
    return Status::Error(Code::kNotFound, "web.www_dir: %s is not a directory", c.www_dir.c_str());
  if (!c.token.empty() && c.token.size() < 8)
    return Status::Error(Code::kInvalidArgument, "web.token: at least 8 characters (or empty: commands off)");
  return ValidateCornerConfig(c.corners);
}

WebServer::WebServer(WebConfig config, SubmitFn submit) : impl_(std::make_unique<Impl>()) {
  impl_->config = std::move(config);
  impl_->submit = std::move(submit);
}

WebServer::~WebServer() { Stop(); }

Status WebServer::Configure(int width, int height) {
  SH_TRY(ValidateWebConfig(impl_->config));
  SH_TRY(impl_->exchange.Configure(width, height));
  return impl_->measurer.Configure(width, height, impl_->config.corners);
}

ControllerLink& WebServer::link() { return *impl_; }

Status WebServer::Start() {
  Impl& m = *impl_;
  if (m.started) return Status::Ok();
  if (!m.exchange.configured()) return Status::Error(Code::kFailedPrecondition, "web: Start() before Configure()");
  const WebConfig& c = m.config;
  m.http.new_task_queue = [&m] { return new CappedQueue(m.config.max_connections, m.config.thread_nice, &m.refused); };
  m.http.set_payload_max_length(static_cast<std::size_t>(c.max_request_bytes));
  m.http.set_keep_alive_timeout(2);
  m.http.set_keep_alive_max_count(200);
  m.http.set_read_timeout(5, 0);
  m.http.set_write_timeout(5, 0);
  if (!m.http.set_mount_point("/vendor/three", c.three_dir))
    Log(LogPriority::kWarning, "web: %s is missing (Debian's libjs-three): the 3-D view will not load", c.three_dir.c_str());
  if (!m.http.set_mount_point("/", c.www_dir))
    return Status::Error(Code::kNotFound, "web.www_dir: %s is not a directory", c.www_dir.c_str());
  m.Routes();
  if (c.port == 0) {
    m.bound_port = m.http.bind_to_any_port(c.bind);
    if (m.bound_port <= 0) return Status::Error(Code::kUnavailable, "web: cannot listen on %s (any port)", c.bind.c_str());
  } else {
    if (!m.http.bind_to_port(c.bind, c.port))
      return Status::Error(Code::kUnavailable, "web: cannot listen on %s:%d (in use, or no such address)", c.bind.c_str(),
                           c.port);
    m.bound_port = c.port;
  }
  m.stop.store(false);
  m.builder = std::thread([&m] { m.BuildLoop(); });
  m.listener = std::thread([&m] {
    ServiceThread(m.config.thread_nice, "web-listen");
    m.http.listen_after_bind();
  });
  m.started = true;
  return Status::Ok();
}

void WebServer::Stop() {
  Impl& m = *impl_;
  if (!m.started) return;
  m.stop.store(true);
  m.http.stop();
  if (m.listener.joinable()) m.listener.join();
  if (m.builder.joinable()) m.builder.join();
  m.started = false;
}

int WebServer::port() const { return impl_->bound_port; }
std::uint64_t WebServer::scans_received() const { return impl_->received.load(); }
std::uint64_t WebServer::scans_dropped() const { return impl_->dropped.load(); }
std::uint64_t WebServer::connections_refused() const { return impl_->refused.load(); }

}  // namespace seamhead::fw
