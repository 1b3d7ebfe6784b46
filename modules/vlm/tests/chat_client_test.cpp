#include "pugs/vlm/chat_client.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "loopback_server.h"
#include "pugs/core/log.h"

namespace pugs::vlm {
namespace {

using testing::Answer;
using testing::CannedResponse;
using testing::LoopbackServer;

// Fast retries so the retry cases finish in well under a second each.
ChatClientOptions FastOptions(const LoopbackServer& server) {
  ChatClientOptions options;
  options.endpoint = server.base_url();
  options.model = "test-model";
  options.api_key = "sk-test-client-key";
  options.connect_timeout_s = 2.0;
  options.request_timeout_s = 5.0;
  options.max_attempts = 3;
  options.initial_backoff_s = 0.01;
  options.max_backoff_s = 0.05;
  options.max_retry_after_s = 0.05;
  return options;
}

ChatRequest SmallRequest() { return {"system text", "user text", std::string("\x89PNG fake", 9), 100}; }

std::string BodyOf(const std::string& request) { return request.substr(request.find("\r\n\r\n") + 4); }

class VlmChatClient : public ::testing::Test {
 protected:
  void SetUp() override { SetVerbosity(Verbosity::kQuiet); }
  void TearDown() override { SetVerbosity(Verbosity::kNormal); }
};

TEST_F(VlmChatClient, SuccessSendsTheDocumentedRequest) {
  LoopbackServer server({Answer("hello")});
  const ChatResult result = CompleteChat(FastOptions(server), SmallRequest());
  ASSERT_TRUE(result.ok()) << result.error;
  EXPECT_EQ(result.content, "hello");
  EXPECT_EQ(result.attempts, 1);
  EXPECT_EQ(result.finish_reason, "stop");
  ASSERT_EQ(server.request_count(), 1);
  const std::string request = server.requests()[0];
  EXPECT_EQ(request.rfind("POST /v1/chat/completions HTTP/1.1\r\n", 0), 0u) << request.substr(0, 80);
  EXPECT_NE(request.find("Authorization: Bearer sk-test-client-key\r\n"), std::string::npos);
  const nlohmann::json body = nlohmann::json::parse(BodyOf(request));
  EXPECT_EQ(body["model"], "test-model");
  EXPECT_EQ(body["temperature"], 0.0);
  EXPECT_EQ(body["seed"], 100);
  EXPECT_EQ(body["messages"][0]["role"], "system");
  EXPECT_EQ(body["messages"][0]["content"], "system text");
  const auto& parts = body["messages"][1]["content"];
  EXPECT_EQ(parts[0]["text"], "user text");
  EXPECT_EQ(parts[1]["image_url"]["url"].get<std::string>().rfind("data:image/png;base64,", 0), 0u);
}

TEST_F(VlmChatClient, NoKeyMeansNoAuthorizationHeader) {
  LoopbackServer server({Answer("hi")});
  ChatClientOptions options = FastOptions(server);
  options.api_key.clear();
  ASSERT_TRUE(CompleteChat(options, SmallRequest()).ok());
  EXPECT_EQ(server.requests()[0].find("Authorization"), std::string::npos);
}

TEST_F(VlmChatClient, RetriesAfter429ThenSucceeds) {
  LoopbackServer server({{429, R"({"error": {"message": "rate limited"}})", {"Retry-After: 1"}, false}, Answer("ok")});
  const ChatResult result = CompleteChat(FastOptions(server), SmallRequest());
  ASSERT_TRUE(result.ok()) << result.error;
  EXPECT_EQ(result.attempts, 2);
  EXPECT_EQ(server.request_count(), 2);
}

TEST_F(VlmChatClient, Gives500ThreeTimesAsAnHttpErrorAfterThreeAttempts) {
  LoopbackServer server({{500, R"({"error": {"message": "internal"}})", {}, false}});
  const ChatResult result = CompleteChat(FastOptions(server), SmallRequest());
  EXPECT_EQ(result.status, ChatStatus::kHttpError);
  EXPECT_EQ(result.http_status, 500);
  EXPECT_EQ(result.attempts, 3);
  EXPECT_EQ(server.request_count(), 3);
  EXPECT_NE(result.error.find("HTTP 500: internal"), std::string::npos) << result.error;
  EXPECT_NE(result.error.find("after 3 attempts"), std::string::npos) << result.error;
}

TEST_F(VlmChatClient, DoesNotRetryOtherClientErrors) {
  LoopbackServer server({{400, R"({"error": {"message": "bad image"}})", {}, false}, Answer("never")});
  const ChatResult result = CompleteChat(FastOptions(server), SmallRequest());
  EXPECT_EQ(result.status, ChatStatus::kHttpError);
  EXPECT_EQ(result.http_status, 400);
  EXPECT_EQ(server.request_count(), 1);
}

TEST_F(VlmChatClient, HangPastTheTimeoutIsRetriedThenReportedAsTimeout) {
  LoopbackServer server({{200, "", {}, true}});
  ChatClientOptions options = FastOptions(server);
  options.request_timeout_s = 0.3;
  options.max_attempts = 2;
  const ChatResult result = CompleteChat(options, SmallRequest());
  EXPECT_EQ(result.status, ChatStatus::kTimeout);
  EXPECT_EQ(result.attempts, 2);
  EXPECT_NE(result.error.find("timeout"), std::string::npos) << result.error;
}

TEST_F(VlmChatClient, HangThenSuccessRecovers) {
  LoopbackServer server({{200, "", {}, true}, Answer("late but fine")});
  ChatClientOptions options = FastOptions(server);
  options.request_timeout_s = 0.3;
  const ChatResult result = CompleteChat(options, SmallRequest());
  ASSERT_TRUE(result.ok()) << result.error;
  EXPECT_EQ(result.content, "late but fine");
}

TEST_F(VlmChatClient, BodyThatIsNotJsonIsABadResponse) {
  LoopbackServer server({{200, "<html>gateway</html>", {}, false}});
  const ChatResult result = CompleteChat(FastOptions(server), SmallRequest());
  EXPECT_EQ(result.status, ChatStatus::kBadResponse);
  EXPECT_EQ(server.request_count(), 1);
}

TEST_F(VlmChatClient, AcceptsContentParts) {
  LoopbackServer server({{200,
                          R"({"choices": [{"message": {"role": "assistant", "content": [{"type": "text", "text": "a"}, {"type": "text", "text": "b"}]}}]})",
                          {}, false}});
  const ChatResult result = CompleteChat(FastOptions(server), SmallRequest());
  ASSERT_TRUE(result.ok()) << result.error;
  EXPECT_EQ(result.content, "ab");
}

TEST_F(VlmChatClient, ConnectionRefusedFailsAtOnce) {
  ChatClientOptions options;
  {
    LoopbackServer server({Answer("x")});
    options = FastOptions(server);
  }  // server gone: its port refuses connections
  const ChatResult result = CompleteChat(options, SmallRequest());
  EXPECT_EQ(result.status, ChatStatus::kConnectionError);
  EXPECT_EQ(result.attempts, 1);
}

TEST_F(VlmChatClient, ErrorMessagesNeverHoldTheKey) {
  LoopbackServer server({{401, R"({"error": {"message": "Incorrect API key provided: sk-test-client-key."}})", {}, false}});
  const ChatResult result = CompleteChat(FastOptions(server), SmallRequest());
  EXPECT_EQ(result.http_status, 401);
  EXPECT_EQ(result.error.find("sk-test-client-key"), std::string::npos) << result.error;
  EXPECT_NE(result.error.find("[redacted]"), std::string::npos);
}

TEST(VlmChatClientUrls, CompletionsUrlAndRecordedEndpoint) {
  EXPECT_EQ(ChatCompletionsUrl("http://localhost:11434/v1"), "http://localhost:11434/v1/chat/completions");
  EXPECT_EQ(ChatCompletionsUrl("http://localhost:8080/v1/"), "http://localhost:8080/v1/chat/completions");
  EXPECT_EQ(ChatCompletionsUrl("https://x/v1/chat/completions"), "https://x/v1/chat/completions");
  EXPECT_EQ(EndpointForRecord("https://user:secret@host/v1/?api-key=abc"), "https://host/v1");
  EXPECT_EQ(EndpointForRecord("http://127.0.0.1:8000/v1"), "http://127.0.0.1:8000/v1");
  EXPECT_EQ(RedactSecret("a KEY b KEY", "KEY"), "a [redacted] b [redacted]");
  EXPECT_EQ(RedactSecret("nothing", ""), "nothing");
}

TEST(VlmChatClientOptionsCheck, RejectsBadValues) {
  ChatClientOptions options;
  EXPECT_TRUE(options.Check());
  options.endpoint = "ftp://x";
  EXPECT_FALSE(options.Check());
  options = ChatClientOptions();
  options.max_attempts = 0;
  EXPECT_FALSE(options.Check());
}

TEST(VlmChatClientBody, JsonModeAddsResponseFormat) {
  ChatClientOptions options;
  options.json_mode = true;
  const nlohmann::json body = nlohmann::json::parse(ChatRequestBody(options, SmallRequest()));
  EXPECT_EQ(body["response_format"]["type"], "json_object");
  EXPECT_EQ(body["stream"], false);
  EXPECT_EQ(body["max_tokens"], 1024);
  options.max_tokens = 0;  // left out for models that refuse it
  EXPECT_FALSE(nlohmann::json::parse(ChatRequestBody(options, SmallRequest())).contains("max_tokens"));
}

}  // namespace
}  // namespace pugs::vlm
