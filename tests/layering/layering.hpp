// The include-layering check: every project #include must go down the layer table that
// docs/CONTRIBUTING.md shows (its ```layers block), so the picture a newcomer reads is the rule the
// build enforces. Table rows: "<layer> <group> <folder pattern>...", where a pattern is a folder
// ("master/cli") or "<folder>/*" (each child folder is one component). A file belongs to the component
// of its most specific pattern (an exact folder beats a "*", a longer one a shorter one).
//
// Rules: a file may include its own component, a component of a lower layer, and another component
// of its own group as long as the group's component graph has no cycle. Anything else (a higher
// layer; the same layer in another group) is a violation, unless the table lists it as
// "allow <from component> -> <to component>" (a known crossing being removed); an "allow" that no
// include needs any more is a violation too, so the list only shrinks.
//
// An include is resolved like the compiler would: relative to the including file's folder first,
// then as the path tail of a file in the tree (include folders are the tails' roots). Includes that
// name no file of the tree (the standard library, Debian packages, generated headers) are not checked.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace dieselmpc::layering {

struct Row {
  int layer = 0;
  std::string group;
  std::vector<std::string> patterns;
};

struct Allowed {
  std::string from, to;
};

struct Table {
  std::vector<Row> rows;
  std::vector<Allowed> allowed;
};

// Parses the first ```layers fenced block of a Markdown text; throws std::runtime_error naming the
// line when a row is malformed or there is no such block.
Table parse_table(const std::string& markdown);

// What is wrong in the tree at `root` (scanning the top folders the table's patterns name), one
// message per problem: "<file>:<line>: <component> (layer n, group g) includes <header> of <component>
// (layer m, group h)", group cycles, files no pattern covers, stale "allow" rows. Empty = clean.
std::vector<std::string> check_tree(const std::filesystem::path& root, const Table& table);

}  // namespace dieselmpc::layering
