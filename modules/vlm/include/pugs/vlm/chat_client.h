/// \file chat_client.h
/// \brief A small OpenAI chat-completions client (libcurl): `POST {endpoint}/chat/completions`
/// with a system message and one user turn holding text and a base64 PNG data URL.
/// Temperature and seed are always sent. Timeouts, 429 and 5xx are retried with exponential
/// backoff (Retry-After respected up to a bound); other 4xx fail at once. The API key goes
/// only into the Authorization header and is redacted from every message.
#pragma once

#include <string>

namespace pugs::vlm {

struct ChatClientOptions {
  std::string endpoint = "https://api.openai.com/v1";  ///< Base URL (or the full .../chat/completions).
  std::string model = "gpt-4o";
  std::string api_key;              ///< Empty: no Authorization header (local servers).
  double connect_timeout_s = 10.0;  ///< TCP/TLS connect limit per attempt.
  double request_timeout_s = 180.0; ///< Whole-request limit per attempt (local vision models are slow).
  int max_attempts = 4;             ///< Tries in all, for retryable failures.
  double initial_backoff_s = 2.0;   ///< Wait before the 2nd try; doubles each time.
  double max_backoff_s = 30.0;      ///< Cap of the doubling wait.
  double max_retry_after_s = 60.0;  ///< Cap on a server's Retry-After.
  double temperature = 0.0;
  int seed = 100;
  int max_tokens = 1024;            ///< 0: not sent (models that refuse max_tokens).
  bool json_mode = false;  ///< Send response_format json_object (not every server supports it).
  bool Check() const;
};

struct ChatRequest {
  std::string system_message;
  std::string user_text;
  std::string image_png;  ///< Raw PNG bytes; empty = text only.
  int seed = 100;
};

enum class ChatStatus { kOk, kTimeout, kHttpError, kConnectionError, kBadResponse };

struct ChatResult {
  ChatStatus status = ChatStatus::kBadResponse;
  std::string content;        ///< The assistant message text (kOk).
  std::string finish_reason;  ///< "stop", "length", ...
  std::string served_model;   ///< "model" of the response, if given.
  long http_status = 0;       ///< Last HTTP status (0 if none).
  int attempts = 0;           ///< Requests made.
  std::string error;          ///< One line, key redacted (not kOk).
  bool ok() const { return status == ChatStatus::kOk; }
};

/// \brief `{endpoint}/chat/completions`, unless `endpoint` already ends with it.
std::string ChatCompletionsUrl(const std::string& endpoint);

/// \brief The endpoint as it may be recorded: user info and query string removed (both
/// can hold credentials), trailing '/' dropped.
std::string EndpointForRecord(const std::string& endpoint);

/// \brief `text` with every occurrence of `secret` replaced by "[redacted]".
std::string RedactSecret(std::string text, const std::string& secret);

/// \brief The JSON request body (exposed for tests).
std::string ChatRequestBody(const ChatClientOptions& options, const ChatRequest& request);

/// \brief Sends the request, retrying as documented above. Never throws for network or
/// server failures: they come back in ChatResult.
ChatResult CompleteChat(const ChatClientOptions& options, const ChatRequest& request);

}  // namespace pugs::vlm
