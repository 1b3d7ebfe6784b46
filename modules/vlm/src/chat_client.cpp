#include "pugs/vlm/chat_client.h"

#include <curl/curl.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <mutex>
#include <thread>

#include "pugs/core/app.h"
#include "pugs/core/log.h"
#include "pugs/core/options.h"
#include "pugs/vlm/encoding.h"

namespace pugs::vlm {
namespace {

using nlohmann::json;

constexpr std::size_t kMaxResponseBytes = 16u << 20;

void EnsureCurlInitialised() {
  static std::once_flag once;
  std::call_once(once, [] { curl_global_init(CURL_GLOBAL_DEFAULT); });
}

struct ResponseBuffer {
  std::string body;
  double retry_after_s = -1.0;
  bool too_large = false;
};

std::size_t WriteBody(char* data, std::size_t size, std::size_t count, void* user) {
  auto* buffer = static_cast<ResponseBuffer*>(user);
  const std::size_t bytes = size * count;
  if (buffer->body.size() + bytes > kMaxResponseBytes) {
    buffer->too_large = true;
    return 0;  // aborts the transfer
  }
  buffer->body.append(data, bytes);
  return bytes;
}

// Retry-After is either delay-seconds or an HTTP date.
std::size_t ReadHeader(char* data, std::size_t size, std::size_t count, void* user) {
  auto* buffer = static_cast<ResponseBuffer*>(user);
  const std::size_t bytes = size * count;
  std::string line(data, bytes);
  const std::string name = "retry-after:";
  if (line.size() > name.size()) {
    std::string lower = line.substr(0, name.size());
    std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return std::tolower(c); });
    if (lower == name) {
      std::string value = line.substr(name.size());
      value.erase(0, value.find_first_not_of(" \t"));
      while (!value.empty() && (value.back() == '\r' || value.back() == '\n' || value.back() == ' ')) value.pop_back();
      char* end = nullptr;
      const double seconds = std::strtod(value.c_str(), &end);
      if (end && *end == '\0' && !value.empty() && seconds >= 0) {
        buffer->retry_after_s = seconds;
      } else {
        const time_t when = curl_getdate(value.c_str(), nullptr);
        if (when > 0) buffer->retry_after_s = std::max(0.0, std::difftime(when, std::time(nullptr)));
      }
    }
  }
  return bytes;
}

std::string FormatSeconds(double seconds) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.1f s", seconds);
  return text;
}

// The most useful line of an error body: OpenAI-style error.message, else its start.
std::string ErrorSummary(const std::string& body) {
  const json parsed = json::parse(body, nullptr, false);
  std::string message;
  if (!parsed.is_discarded() && parsed.is_object() && parsed.contains("error")) {
    const json& error = parsed["error"];
    if (error.is_object() && error.contains("message") && error["message"].is_string()) message = error["message"];
    else if (error.is_string()) message = error;
  }
  if (message.empty()) message = body;
  for (char& c : message)
    if (c == '\n' || c == '\r' || c == '\t') c = ' ';
  if (message.size() > 200) message = message.substr(0, 200) + "...";
  return message;
}

enum class AttemptKind { kDone, kRetry, kFail };

struct AttemptOutcome {
  AttemptKind kind = AttemptKind::kFail;
  ChatResult result;
  double retry_after_s = -1.0;
};

AttemptOutcome InterpretBody(const std::string& body, long http_status) {
  AttemptOutcome outcome;
  outcome.result.http_status = http_status;
  const json parsed = json::parse(body, nullptr, false);
  if (parsed.is_discarded() || !parsed.is_object()) {
    outcome.result.status = ChatStatus::kBadResponse;
    outcome.result.error = "HTTP " + std::to_string(http_status) + " with a body that is not JSON: " + ErrorSummary(body);
    return outcome;
  }
  if (!parsed.contains("choices") || !parsed["choices"].is_array() || parsed["choices"].empty() ||
      !parsed["choices"][0].is_object() || !parsed["choices"][0].contains("message") ||
      !parsed["choices"][0]["message"].is_object()) {
    outcome.result.status = ChatStatus::kBadResponse;
    outcome.result.error = "response has no choices[0].message: " + ErrorSummary(body);
    return outcome;
  }
  const json& choice = parsed["choices"][0];
  const json& content = choice["message"].value("content", json());
  std::string text;
  if (content.is_string()) {
    text = content.get<std::string>();
  } else if (content.is_array()) {  // some servers return content parts
    for (const json& part : content)
      if (part.is_object() && part.value("type", "") == "text" && part.contains("text") && part["text"].is_string())
        text += part["text"].get<std::string>();
  }
  if (text.empty()) {
    outcome.result.status = ChatStatus::kBadResponse;
    outcome.result.error = "response message has no text content";
    return outcome;
  }
  outcome.kind = AttemptKind::kDone;
  outcome.result.status = ChatStatus::kOk;
  outcome.result.content = std::move(text);
  if (choice.contains("finish_reason") && choice["finish_reason"].is_string())
    outcome.result.finish_reason = choice["finish_reason"];
  if (parsed.contains("model") && parsed["model"].is_string()) outcome.result.served_model = parsed["model"];
  return outcome;
}

AttemptOutcome Attempt(CURL* curl, const ChatClientOptions& options, const std::string& url,
                       const std::string& body) {
  ResponseBuffer buffer;
  curl_slist* headers = nullptr;
  headers = curl_slist_append(headers, "Content-Type: application/json");
  headers = curl_slist_append(headers, "Accept: application/json");
  std::string authorization;
  if (!options.api_key.empty()) {
    authorization = "Authorization: Bearer " + options.api_key;
    headers = curl_slist_append(headers, authorization.c_str());
  }
  const std::string user_agent = "pugs_vlm/" + VersionString();
  curl_easy_reset(curl);
  curl_easy_setopt(curl, CURLOPT_URL, url.c_str());
  curl_easy_setopt(curl, CURLOPT_PROTOCOLS_STR, "http,https");
  curl_easy_setopt(curl, CURLOPT_HTTPHEADER, headers);
  curl_easy_setopt(curl, CURLOPT_POST, 1L);
  curl_easy_setopt(curl, CURLOPT_POSTFIELDS, body.data());
  curl_easy_setopt(curl, CURLOPT_POSTFIELDSIZE_LARGE, static_cast<curl_off_t>(body.size()));
  curl_easy_setopt(curl, CURLOPT_WRITEFUNCTION, WriteBody);
  curl_easy_setopt(curl, CURLOPT_WRITEDATA, &buffer);
  curl_easy_setopt(curl, CURLOPT_HEADERFUNCTION, ReadHeader);
  curl_easy_setopt(curl, CURLOPT_HEADERDATA, &buffer);
  curl_easy_setopt(curl, CURLOPT_CONNECTTIMEOUT_MS, static_cast<long>(options.connect_timeout_s * 1000));
  curl_easy_setopt(curl, CURLOPT_TIMEOUT_MS, static_cast<long>(options.request_timeout_s * 1000));
  curl_easy_setopt(curl, CURLOPT_NOSIGNAL, 1L);             // timeouts without SIGALRM, thread-safe
  curl_easy_setopt(curl, CURLOPT_FOLLOWLOCATION, 0L);       // a redirect must not carry the key
  curl_easy_setopt(curl, CURLOPT_NOPROXY, "localhost,127.0.0.1,::1");  // loopback never via a proxy
  curl_easy_setopt(curl, CURLOPT_ACCEPT_ENCODING, "");
  curl_easy_setopt(curl, CURLOPT_USERAGENT, user_agent.c_str());
  const CURLcode code = curl_easy_perform(curl);
  curl_slist_free_all(headers);
  // Our copy of the header holds the key; clear it rather than leave it in freed memory.
  std::fill(authorization.begin(), authorization.end(), '\0');

  AttemptOutcome outcome;
  long http_status = 0;
  curl_easy_getinfo(curl, CURLINFO_RESPONSE_CODE, &http_status);
  outcome.result.http_status = http_status;
  if (code != CURLE_OK) {
    if (buffer.too_large) {
      outcome.result.status = ChatStatus::kBadResponse;
      outcome.result.error = "response larger than 16 MiB";
      return outcome;
    }
    const bool timed_out = code == CURLE_OPERATION_TIMEDOUT;
    const bool transient = code == CURLE_GOT_NOTHING || code == CURLE_RECV_ERROR ||
                           code == CURLE_SEND_ERROR || code == CURLE_PARTIAL_FILE;
    outcome.kind = timed_out || transient ? AttemptKind::kRetry : AttemptKind::kFail;
    outcome.result.status = timed_out ? ChatStatus::kTimeout : ChatStatus::kConnectionError;
    if (timed_out) {
      outcome.result.error = "no answer within the timeout (" + FormatSeconds(options.request_timeout_s) + ")";
    } else if (code == CURLE_COULDNT_CONNECT) {
      outcome.result.error = "cannot connect (is the server running and the URL right?)";
    } else {
      outcome.result.error = curl_easy_strerror(code);
    }
    return outcome;
  }
  if (http_status >= 200 && http_status < 300) return InterpretBody(buffer.body, http_status);
  outcome.result.status = ChatStatus::kHttpError;
  outcome.result.error = "HTTP " + std::to_string(http_status) + ": " + ErrorSummary(buffer.body);
  outcome.kind = (http_status == 429 || http_status >= 500) ? AttemptKind::kRetry : AttemptKind::kFail;
  outcome.retry_after_s = buffer.retry_after_s;
  return outcome;
}

}  // namespace

bool ChatClientOptions::Check() const {
  PUGS_CHECK_OPTION(!endpoint.empty(), "the endpoint URL is empty (--url or PUGS_VLM_URL)");
  PUGS_CHECK_OPTION(endpoint.rfind("http://", 0) == 0 || endpoint.rfind("https://", 0) == 0,
                    "the endpoint URL must start with http:// or https://");
  PUGS_CHECK_OPTION(!model.empty(), "the model name is empty (--model or PUGS_VLM_MODEL)");
  PUGS_CHECK_OPTION_GT(connect_timeout_s, 0.0);
  PUGS_CHECK_OPTION_GT(request_timeout_s, 0.0);
  PUGS_CHECK_OPTION_GE(max_attempts, 1);
  PUGS_CHECK_OPTION_LE(max_attempts, 20);
  PUGS_CHECK_OPTION_GE(initial_backoff_s, 0.0);
  PUGS_CHECK_OPTION_GE(max_backoff_s, initial_backoff_s);
  PUGS_CHECK_OPTION_GE(max_retry_after_s, 0.0);
  PUGS_CHECK_OPTION_GE(temperature, 0.0);
  PUGS_CHECK_OPTION_LE(temperature, 2.0);
  PUGS_CHECK_OPTION_GE(max_tokens, 0);
  return true;
}

std::string ChatCompletionsUrl(const std::string& endpoint) {
  std::string base = endpoint;
  while (!base.empty() && base.back() == '/') base.pop_back();
  const std::string suffix = "/chat/completions";
  if (base.size() >= suffix.size() && base.compare(base.size() - suffix.size(), suffix.size(), suffix) == 0)
    return base;
  return base + suffix;
}

std::string EndpointForRecord(const std::string& endpoint) {
  std::string url = endpoint.substr(0, endpoint.find_first_of("?#"));
  const std::size_t scheme = url.find("://");
  if (scheme != std::string::npos) {
    const std::size_t host_begin = scheme + 3;
    const std::size_t path_begin = url.find('/', host_begin);
    const std::size_t at = url.find('@', host_begin);
    if (at != std::string::npos && (path_begin == std::string::npos || at < path_begin))
      url.erase(host_begin, at + 1 - host_begin);
  }
  while (!url.empty() && url.back() == '/') url.pop_back();
  return url;
}

std::string RedactSecret(std::string text, const std::string& secret) {
  if (secret.empty()) return text;
  std::size_t pos = 0;
  while ((pos = text.find(secret, pos)) != std::string::npos) {
    text.replace(pos, secret.size(), "[redacted]");
    pos += 10;
  }
  return text;
}

std::string ChatRequestBody(const ChatClientOptions& options, const ChatRequest& request) {
  json user_content = json::array();
  if (!request.user_text.empty()) user_content.push_back({{"type", "text"}, {"text", request.user_text}});
  if (!request.image_png.empty()) {
    user_content.push_back({{"type", "image_url"},
                            {"image_url", {{"url", "data:image/png;base64," + Base64Encode(request.image_png)}}}});
  }
  json body = {{"model", options.model},
               {"temperature", options.temperature},
               {"seed", request.seed},
               {"stream", false},
               {"messages",
                json::array({{{"role", "system"}, {"content", request.system_message}},
                             {{"role", "user"}, {"content", user_content}}})}};
  if (options.max_tokens > 0) body["max_tokens"] = options.max_tokens;  // 0: not sent
  if (options.json_mode) body["response_format"] = {{"type", "json_object"}};
  return body.dump(-1, ' ', false, json::error_handler_t::replace);
}

ChatResult CompleteChat(const ChatClientOptions& options, const ChatRequest& request) {
  EnsureCurlInitialised();
  const std::string url = ChatCompletionsUrl(options.endpoint);
  const std::string where = EndpointForRecord(options.endpoint);
  const std::string body = ChatRequestBody(options, request);
  CURL* curl = curl_easy_init();
  ChatResult result;
  if (!curl) {
    result.status = ChatStatus::kConnectionError;
    result.error = "cannot initialise libcurl";
    return result;
  }
  double backoff_s = options.initial_backoff_s;
  for (int attempt = 1; attempt <= options.max_attempts; ++attempt) {
    AttemptOutcome outcome = Attempt(curl, options, url, body);
    outcome.result.attempts = attempt;
    outcome.result.error = RedactSecret(outcome.result.error, options.api_key);
    result = std::move(outcome.result);
    if (outcome.kind != AttemptKind::kRetry) break;
    if (attempt == options.max_attempts) {
      result.error += " (after " + std::to_string(attempt) + " attempts)";
      break;
    }
    double wait_s = std::min(backoff_s, options.max_backoff_s);
    if (outcome.retry_after_s >= 0) wait_s = std::min(outcome.retry_after_s, options.max_retry_after_s);
    LogWarn(where + ": " + result.error + "; retrying in " + FormatSeconds(wait_s) + " (attempt " +
            std::to_string(attempt + 1) + " of " + std::to_string(options.max_attempts) + ")");
    std::this_thread::sleep_for(std::chrono::duration<double>(wait_s));
    backoff_s = std::min(backoff_s * 2, options.max_backoff_s);
  }
  curl_easy_cleanup(curl);
  return result;
}

}  // namespace pugs::vlm
