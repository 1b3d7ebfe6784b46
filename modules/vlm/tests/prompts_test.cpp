#include "pugs/vlm/prompts.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>

#include "pugs/core/error.h"
#include "test_scene.h"

namespace pugs::vlm {
namespace {

TEST(VlmPrompts, ShippedPromptsAskForEverythingTheParserNeeds) {
  const std::vector<std::string> versions = ShippedPromptVersions();
  ASSERT_GE(versions.size(), 2u);
  EXPECT_NE(std::find(versions.begin(), versions.end(), kDefaultPromptVersion), versions.end());
  for (const std::string& version : versions) {
    SCOPED_TRACE(version);
    const Prompt prompt = LoadPrompt(version);
    EXPECT_EQ(prompt.version, version);
    EXPECT_FALSE(prompt.user_text.empty());
    EXPECT_EQ(prompt.sha256.size(), 64u);
    for (const char* needed : {"description", "materials", "density_kg_m3", "pure_volume_m3", "kg/m^3", "m^3"})
      EXPECT_NE(prompt.system_message.find(needed), std::string::npos) << needed;
    EXPECT_EQ(prompt.system_message.find("---- user ----"), std::string::npos);
  }
  const Prompt full = LoadPrompt("materials_full_v1");
  for (const char* needed : {"youngs_modulus_gpa", "Shore A", "Shore D", "friction"})
    EXPECT_NE(full.system_message.find(needed), std::string::npos) << needed;
}

TEST(VlmPrompts, CustomPromptFilesAndErrors) {
  const testing::TempDir dir("prompts");
  std::ofstream(dir / "my_prompt_v3.txt") << "Describe the materials.\n---- user ----\nHere it is.\n";
  const Prompt prompt = LoadPrompt((dir / "my_prompt_v3.txt").string());
  EXPECT_EQ(prompt.version, "my_prompt_v3");
  EXPECT_EQ(prompt.system_message, "Describe the materials.");
  EXPECT_EQ(prompt.user_text, "Here it is.");
  std::ofstream(dir / "no_separator.txt") << "Only a system message.\n";
  EXPECT_THROW(LoadPrompt((dir / "no_separator.txt").string()), DataError);
  EXPECT_THROW(LoadPrompt("materials_density_v99"), OptionError);
  EXPECT_THROW(LoadPrompt((dir / "absent.txt").string()), DataError);
}

}  // namespace
}  // namespace pugs::vlm
