#include "layering.hpp"

#include <algorithm>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <regex>
#include <set>
#include <sstream>
#include <stdexcept>

namespace dieselmpc::layering {
namespace fs = std::filesystem;

namespace {

std::vector<std::string> words(const std::string& line) {
  std::istringstream in(line.substr(0, line.find('#')));
  std::vector<std::string> w;
  for (std::string s; in >> s;) w.push_back(s);
  return w;
}

struct Component {
  std::string name;  // the folder, e.g. "master/paper"
  const Row* row = nullptr;
};

// The component of a tree-relative file path, or nullopt when no pattern covers it.
std::optional<Component> component_of(const std::string& file, const Table& t) {
  std::optional<Component> best;
  int best_rank = -1;
  for (const Row& r : t.rows)
    for (const std::string& p : r.patterns) {
      const bool wild = p.size() > 2 && p.ends_with("/*");
      const std::string folder = wild ? p.substr(0, p.size() - 2) : p;
      if (!file.starts_with(folder + "/")) continue;
      std::string name = folder;
      if (wild) {
        const std::string rest = file.substr(folder.size() + 1);
        const auto slash = rest.find('/');
        if (slash == std::string::npos) continue;  // a file directly in the parent: no child component
        name.append("/").append(rest, 0, slash);
      }
      const int rank = static_cast<int>(folder.size()) * 2 + (wild ? 0 : 1);
      if (rank > best_rank) best_rank = rank, best = Component{name, &r};
    }
  return best;
}

bool is_source(const fs::path& p) {
  const std::string e = p.extension().string();
  return e == ".hpp" || e == ".h" || e == ".cpp" || e == ".c" || e == ".cc" || e == ".hh";
}

std::string describe(const Component& c) {
  return c.name + " (layer " + std::to_string(c.row->layer) + ", group " + c.row->group + ")";
}

}  // namespace

Table parse_table(const std::string& markdown) {
  std::istringstream in(markdown);
  Table t;
  bool inside = false, found = false;
  int n = 0;
  for (std::string line; std::getline(in, line);) {
    ++n;
    if (!inside) {
      if (!found && line.rfind("```layers", 0) == 0) inside = found = true;
      continue;
    }
    if (line.rfind("```", 0) == 0) break;
    const auto w = words(line);
    if (w.empty()) continue;
    const std::string where = "layer table line " + std::to_string(n) + " ('" + line + "')";
    if (w[0] == "allow") {
      if (w.size() != 4 || w[2] != "->") throw std::runtime_error(where + ": expected 'allow <from> -> <to>'");
      t.allowed.push_back({w[1], w[3]});
      continue;
    }
    if (w.size() < 3 || w[0].find_first_not_of("0123456789") != std::string::npos)
      throw std::runtime_error(where + ": expected '<layer number> <group> <folder>...'");
    t.rows.push_back({std::stoi(w[0]), w[1], {w.begin() + 2, w.end()}});
  }
  if (!found) throw std::runtime_error("no ```layers block in the text");
  if (t.rows.empty()) throw std::runtime_error("the ```layers block has no rows");
  return t;
}

std::vector<std::string> check_tree(const fs::path& root, const Table& table) {
  std::vector<std::string> problems;
  // The tree's files: the top folders the patterns name.
  std::set<std::string> tops;
  for (const Row& r : table.rows)
    for (const std::string& p : r.patterns) tops.insert(p.substr(0, p.find('/')));
  std::vector<std::string> files;
  for (const std::string& top : tops) {
    if (!fs::is_directory(root / top)) continue;
    for (const auto& e : fs::recursive_directory_iterator(root / top))
      if (e.is_regular_file() && is_source(e.path())) files.push_back(fs::relative(e.path(), root).generic_string());
  }
  std::sort(files.begin(), files.end());
  const std::set<std::string> file_set(files.begin(), files.end());

  const std::regex include_re(R"(^\s*#\s*include\s*[<"]([^">]+)[">])");
  std::map<std::string, std::map<std::string, std::string>> group_edges;  // group -> "from|to" -> first site
  std::set<std::pair<std::string, std::string>> allowed_used;
  for (const std::string& file : files) {
    const auto from = component_of(file, table);
    if (!from) {
      problems.push_back(file + ": in no folder of the layer table");
      continue;
    }
    std::ifstream in(root / file);
    int line_no = 0;
    for (std::string line; std::getline(in, line);) {
      ++line_no;
      std::smatch m;
      if (!std::regex_search(line, m, include_re)) continue;
      const std::string inc = m[1];
      // Resolve: the including file's folder first, then every file whose path ends in "/<inc>".
      std::vector<std::string> targets;
      const std::string local = (fs::path(file).parent_path() / inc).lexically_normal().generic_string();
      if (file_set.count(local)) {
        targets.push_back(local);
      } else {
        for (const std::string& f : files)
          if (f.size() > inc.size() && f.ends_with(inc) && f[f.size() - inc.size() - 1] == '/') targets.push_back(f);
      }
      if (targets.empty()) continue;  // not a file of the tree
      std::vector<std::pair<Component, bool>> verdicts;
      for (const std::string& target : targets) {
        const auto to = component_of(target, table);
        if (!to) continue;  // reported as "in no folder" on its own
        bool ok = to->name == from->name || to->row->layer < from->row->layer ||
                  (to->row->group == from->row->group && to->row->layer == from->row->layer);
        if (to->name != from->name && to->row->group == from->row->group && to->row->layer == from->row->layer)
          group_edges[from->row->group].emplace(from->name + "|" + to->name, file + ":" + std::to_string(line_no));
        if (!ok)
          for (const Allowed& a : table.allowed)
            if (a.from == from->name && a.to == to->name) ok = true, allowed_used.insert({a.from, a.to});
        verdicts.emplace_back(*to, ok);
      }
      if (verdicts.empty() || std::any_of(verdicts.begin(), verdicts.end(), [](const auto& v) { return v.second; }))
        continue;
      problems.push_back(file + ":" + std::to_string(line_no) + ": " + describe(*from) + " includes \"" + inc +
                         "\" of " + describe(verdicts.front().first));
    }
  }
  // Within a group, the component graph must be acyclic: report every cycle once, by its smallest member.
  for (const auto& [group, edges] : group_edges) {
    std::map<std::string, std::vector<std::string>> next;
    for (const auto& [key, site] : edges) {
      const auto bar = key.find('|');
      next[key.substr(0, bar)].push_back(key.substr(bar + 1));
    }
    std::set<std::string> reported;
    for (const auto& [start, _] : next) {
      // Depth-first search for a path from start back to start through members not smaller than start.
      std::vector<std::string> path{start};
      std::set<std::string> seen;
      std::function<bool(const std::string&)> dfs = [&](const std::string& node) {
        for (const std::string& n : next[node]) {
          if (n == start) return true;
          if (n < start || seen.count(n)) continue;
          seen.insert(n);
          path.push_back(n);
          if (dfs(n)) return true;
          path.pop_back();
        }
        return false;
      };
      if (!dfs(start) || reported.count(start)) continue;
      std::string text = "cycle in group " + group + ": ";
      for (std::size_t i = 0; i < path.size(); ++i) {
        const std::string& a = path[i];
        const std::string& b = i + 1 < path.size() ? path[i + 1] : start;
        text += a + " -> (" + edges.at(a + "|" + b) + ") ";
        reported.insert(a);
      }
      problems.push_back(text + start);
    }
  }
  for (const Allowed& a : table.allowed)
    if (!allowed_used.count({a.from, a.to}))
      problems.push_back("layer table: 'allow " + a.from + " -> " + a.to + "' is no longer needed: remove it");
  return problems;
}

}  // namespace dieselmpc::layering
