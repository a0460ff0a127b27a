// The operator page's server (docs/web.md): the head's own HTTP server on a configured port, in its
// own threads at a lower priority. It gets the service's status and each finished scan through a
// ControllerLink (source host) — the scan is copied into a triple buffer on the scan thread, nothing
// allocated, nothing waited for — and rebuilds everything it serves from that copy on its own
// threads. Commands from the page go to the same state machine as the PLC's, with the same refusals.
// HTTP is cpp-httplib (Debian's libcpp-httplib, docs/web.md says why).
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "algo/core/status.h"
#include "algo/corner_measure.h"
#include "comms/head_link.h"

namespace seamhead::fw {

class ControllerLink;

struct WebConfig {
  std::string bind = "0.0.0.0";
  int port = 8080;             // 0: any free port (tests)
  std::string token;           // empty: commands from the page are off
  std::string www_dir;         // the page's static files
  std::string three_dir = "/usr/share/javascript/three";  // Debian's libjs-three, served as /vendor/three
  int max_connections = 16;    // served at once; more get 503
  int max_request_bytes = 16384;
  int image_scale = 2;         // default of ?scale
  int cloud_step = 4;          // default of ?step
  int thread_nice = 5;         // the server's threads run below the scan's priority
  std::string source;          // result.json's "source" ("sim:<scene>", "v4l2")
  CornerConfig corners;
};

Status ValidateWebConfig(const WebConfig& config);

class WebServer {
 public:
  // A command from the page, answered at once (HeadService::Submit with source host).
  using SubmitFn = std::function<comms::CommandOutcome(const comms::Command&)>;
  WebServer(WebConfig config, SubmitFn submit);
  ~WebServer();
  WebServer(const WebServer&) = delete;
  WebServer& operator=(const WebServer&) = delete;

  // Sizes the scan buffers and the corner measurer for the head's images (start-up; allocates).
  Status Configure(int width, int height);
  // The link to add to the service (status and scans in).
  ControllerLink& link();
  // Binds (errors name the address) and starts the threads. Stop() is idempotent.
  Status Start();
  void Stop();
  int port() const;

  // Scans the scan thread handed over / could not hand over (a scan of another size).
  std::uint64_t scans_received() const;
  std::uint64_t scans_dropped() const;
  // Connections answered 503 because max_connections were busy.
  std::uint64_t connections_refused() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace seamhead::fw
