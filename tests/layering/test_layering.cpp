#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <unistd.h>

#include "dieselmpc/test_paths.hpp"
#include "layering.hpp"

namespace fs = std::filesystem;
using namespace dieselmpc::layering;

namespace {

std::string read_text(const fs::path& file) {
  std::ifstream in(file);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string joined(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += "  " + x + "\n";
  return s;
}

// A small tree in a scratch folder, removed at the end.
struct Tree {
  fs::path root = fs::temp_directory_path() / ("dmpc_layering_" + std::to_string(::getpid()));
  Tree() { fs::remove_all(root); }
  ~Tree() { fs::remove_all(root); }
  void file(const std::string& path, const std::string& text) {
    fs::create_directories((root / path).parent_path());
    std::ofstream(root / path) << text;
  }
};

constexpr const char* kTable = R"(
Some prose.
```layers
# layer group  folders
0 lib    lib/*
2 core   master/system
3 steps  master/*
4 cli    master/cli
5 tests  tests/*
```
)";

// The good tree: every include goes down, or sideways in the steps without a cycle.
void good_tree(Tree& t) {
  t.file("lib/csv/include/dieselmpc/csv/csv.hpp", "#pragma once\n#include <vector>\n");
  t.file("lib/csv/src/csv.cpp", "#include \"dieselmpc/csv/csv.hpp\"\n");
  t.file("master/system/system.hpp", "#include \"dieselmpc/csv/csv.hpp\"\n");
  t.file("master/cycles/cycles.hpp", "#include \"system/system.hpp\"\n");
  t.file("master/paper/paper.cpp", "#include \"cycles/cycles.hpp\"\n#include \"paper.hpp\"\n");
  t.file("master/paper/paper.hpp", "#pragma once\n");
  t.file("master/cli/main.cpp", "#include \"paper/paper.hpp\"\n#include <gtest/gtest.h>\n");
  t.file("tests/paper/test.cpp", "#include \"paper/paper.hpp\"\n#include \"../support/kit.hpp\"\n");
  t.file("tests/support/kit.hpp", "#include \"cli/none.hpp\"\n");  // names no file: not checked
}

}  // namespace

TEST(Layering, TableParsesAndRejectsMalformedRows) {
  const Table t = parse_table(kTable);
  ASSERT_EQ(t.rows.size(), 5u);
  EXPECT_EQ(t.rows[1].group, "core");
  EXPECT_EQ(t.rows[2].patterns, std::vector<std::string>{"master/*"});
  EXPECT_THROW(parse_table("no block"), std::runtime_error);
  EXPECT_THROW(parse_table("```layers\nx lib lib/*\n```\n"), std::runtime_error);
  EXPECT_THROW(parse_table("```layers\n0 lib lib/*\nallow a b\n```\n"), std::runtime_error);
}

// The self-test: the check passes a good tree and fails each kind of bad include.
TEST(Layering, SelfTestCatchesEveryKindOfWrongInclude) {
  Tree t;
  good_tree(t);
  const Table table = parse_table(kTable);
  EXPECT_EQ(check_tree(t.root, table), std::vector<std::string>{}) << joined(check_tree(t.root, table));

  // Upwards: a bottom library including a step.
  t.file("lib/csv/src/bad.cpp", "#include \"paper/paper.hpp\"\n");
  auto p = check_tree(t.root, table);
  ASSERT_EQ(p.size(), 1u) << joined(p);
  EXPECT_EQ(p[0], "lib/csv/src/bad.cpp:1: lib/csv (layer 0, group lib) includes \"paper/paper.hpp\" of "
                  "master/paper (layer 3, group steps)");
  fs::remove(t.root / "lib/csv/src/bad.cpp");

  // A step including the CLI on top.
  t.file("master/cycles/cycles.cpp", "// header\n#include \"cycles/cycles.hpp\"\n#include \"cli/main.cpp\"\n");
  p = check_tree(t.root, table);
  ASSERT_EQ(p.size(), 1u) << joined(p);
  EXPECT_NE(p[0].find("master/cycles/cycles.cpp:3: master/cycles (layer 3, group steps) includes \"cli/main.cpp\""),
            std::string::npos) << p[0];

  // ... unless the table allows that crossing for now; an allow nobody needs is stale.
  Table allowing = table;
  allowing.allowed.push_back({"master/cycles", "master/cli"});
  EXPECT_EQ(check_tree(t.root, allowing), std::vector<std::string>{});
  fs::remove(t.root / "master/cycles/cycles.cpp");
  p = check_tree(t.root, allowing);
  ASSERT_EQ(p.size(), 1u);
  EXPECT_NE(p[0].find("'allow master/cycles -> master/cli' is no longer needed"), std::string::npos) << p[0];

  // Steps using each other in a cycle (cycles -> paper while paper -> cycles).
  t.file("master/cycles/loop.cpp", "#include \"paper/paper.hpp\"\n");
  p = check_tree(t.root, table);
  ASSERT_EQ(p.size(), 1u) << joined(p);
  EXPECT_NE(p[0].find("cycle in group steps: master/cycles -> (master/cycles/loop.cpp:1) master/paper -> "
                      "(master/paper/paper.cpp:1) master/cycles"),
            std::string::npos) << p[0];
  fs::remove(t.root / "master/cycles/loop.cpp");

  // A file outside every folder of the table.
  t.file("master/stray.cpp", "\n");
  p = check_tree(t.root, table);
  ASSERT_EQ(p.size(), 1u) << joined(p);
  EXPECT_EQ(p[0], "master/stray.cpp: in no folder of the layer table");
  fs::remove(t.root / "master/stray.cpp");

  // The same layer in another group: a test including a file of a sibling folder with its own group.
  Table two_groups = table;
  two_groups.rows.push_back({5, "bench", {"bench/*"}});
  t.file("bench/paper/bench.cpp", "#include \"../../tests/support/kit.hpp\"\n");
  p = check_tree(t.root, two_groups);
  ASSERT_EQ(p.size(), 1u) << joined(p);
  EXPECT_NE(p[0].find("bench/paper (layer 5, group bench) includes \"../../tests/support/kit.hpp\" of tests/support "
                      "(layer 5, group tests)"),
            std::string::npos) << p[0];
}

// The real tree against the table in docs/CONTRIBUTING.md.
TEST(Layering, TheTreeFollowsTheLayersOfContributingMd) {
  const fs::path doc = fs::path(DMPC_TEST_DOCS_DIR) / "CONTRIBUTING.md";
  ASSERT_TRUE(fs::is_regular_file(doc)) << doc;
  const Table table = parse_table(read_text(doc));
  const auto problems = check_tree(DMPC_TEST_SOURCE_DIR, table);
  EXPECT_TRUE(problems.empty()) << problems.size() << " include(s) cross a layer the wrong way (docs/CONTRIBUTING.md, "
                                << "\"Layers\"):\n" << joined(problems);
}
