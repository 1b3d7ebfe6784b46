// A scripted HTTP/1.1 server on 127.0.0.1 (ephemeral port) that answers like an
// OpenAI-compatible endpoint, for the client and stage tests. One thread, one connection
// at a time; every loop is bounded by the stop flag and by a lifetime limit, so a broken
// test cannot hang the suite.
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <atomic>
#include <chrono>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace pugs::vlm::testing {

struct CannedResponse {
  int status = 200;
  std::string body;
  std::vector<std::string> headers;  ///< Extra header lines, e.g. "Retry-After: 0".
  bool hang = false;                 ///< Read the request, never answer (until the client gives up).
};

/// \brief An OpenAI chat-completions response body whose message content is `content`.
inline std::string ChatCompletionBody(const std::string& content, const std::string& finish_reason = "stop") {
  nlohmann::json body = {
      {"id", "chatcmpl-test"},
      {"object", "chat.completion"},
      {"model", "test-model"},
      {"choices",
       nlohmann::json::array({{{"index", 0},
                               {"message", {{"role", "assistant"}, {"content", content}}},
                               {"finish_reason", finish_reason}}})}};
  return body.dump();
}

inline CannedResponse Answer(const std::string& content) { return {200, ChatCompletionBody(content), {}, false}; }

class LoopbackServer {
 public:
  /// The n-th request gets script[n]; requests past the end get the last entry.
  explicit LoopbackServer(std::vector<CannedResponse> script) : script_(std::move(script)) {
    listen_fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    if (listen_fd_ < 0) throw std::runtime_error("socket() failed");
    int yes = 1;
    ::setsockopt(listen_fd_, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof(yes));
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    address.sin_port = 0;  // ephemeral
    if (::bind(listen_fd_, reinterpret_cast<sockaddr*>(&address), sizeof(address)) != 0 ||
        ::listen(listen_fd_, 8) != 0)
      throw std::runtime_error("bind/listen on 127.0.0.1 failed");
    socklen_t length = sizeof(address);
    ::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&address), &length);
    port_ = ntohs(address.sin_port);
    thread_ = std::thread([this] { Serve(); });
  }
  ~LoopbackServer() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    ::close(listen_fd_);
  }
  LoopbackServer(const LoopbackServer&) = delete;
  LoopbackServer& operator=(const LoopbackServer&) = delete;

  std::string base_url() const { return "http://127.0.0.1:" + std::to_string(port_) + "/v1"; }
  int request_count() const { return request_count_; }
  std::vector<std::string> requests() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return requests_;
  }

 private:
  static constexpr auto kLifetime = std::chrono::seconds(60);
  static constexpr int kPollMs = 20;

  bool Expired() const { return stop_ || std::chrono::steady_clock::now() - started_ > kLifetime; }

  void Serve() {
    while (!Expired()) {
      pollfd listener{listen_fd_, POLLIN, 0};
      if (::poll(&listener, 1, kPollMs) <= 0) continue;
      const int connection = ::accept(listen_fd_, nullptr, nullptr);
      if (connection < 0) continue;
      Handle(connection);
      ::close(connection);
    }
  }

  // Reads headers and a Content-Length body; false if the peer went away or time ran out.
  bool ReadRequest(int connection, std::string* request) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    std::size_t needed = std::string::npos;
    char buffer[65536];
    while (!Expired() && std::chrono::steady_clock::now() < deadline) {
      const std::size_t header_end = request->find("\r\n\r\n");
      if (header_end != std::string::npos && needed == std::string::npos) {
        needed = header_end + 4;
        std::string lower = request->substr(0, header_end);
        for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
        const std::size_t at = lower.find("content-length:");
        if (at != std::string::npos) needed += std::stoul(lower.substr(at + 15));
      }
      if (needed != std::string::npos && request->size() >= needed) return true;
      pollfd peer{connection, POLLIN, 0};
      if (::poll(&peer, 1, kPollMs) <= 0) continue;
      const ssize_t got = ::recv(connection, buffer, sizeof(buffer), 0);
      if (got <= 0) return false;
      request->append(buffer, static_cast<std::size_t>(got));
    }
    return false;
  }

  void Handle(int connection) {
    std::string request;
    if (!ReadRequest(connection, &request)) return;
    CannedResponse response;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      requests_.push_back(request);
      response = script_[std::min<std::size_t>(requests_.size() - 1, script_.size() - 1)];
    }
    ++request_count_;
    if (response.hang) {  // until the client closes (its timeout) or the test ends
      char byte;
      while (!Expired()) {
        pollfd peer{connection, POLLIN, 0};
        if (::poll(&peer, 1, kPollMs) > 0 && ::recv(connection, &byte, 1, 0) <= 0) break;
      }
      return;
    }
    std::string reply = "HTTP/1.1 " + std::to_string(response.status) + " Scripted\r\n";
    reply += "Content-Type: application/json\r\nConnection: close\r\n";
    reply += "Content-Length: " + std::to_string(response.body.size()) + "\r\n";
    for (const std::string& header : response.headers) reply += header + "\r\n";
    reply += "\r\n" + response.body;
    std::size_t sent = 0;
    while (sent < reply.size() && !Expired()) {
      const ssize_t n = ::send(connection, reply.data() + sent, reply.size() - sent, MSG_NOSIGNAL);
      if (n <= 0) break;
      sent += static_cast<std::size_t>(n);
    }
  }

  std::vector<CannedResponse> script_;
  int listen_fd_ = -1;
  int port_ = 0;
  std::atomic<bool> stop_{false};
  std::atomic<int> request_count_{0};
  mutable std::mutex mutex_;
  std::vector<std::string> requests_;
  std::chrono::steady_clock::time_point started_ = std::chrono::steady_clock::now();
  std::thread thread_;
};

}  // namespace pugs::vlm::testing
