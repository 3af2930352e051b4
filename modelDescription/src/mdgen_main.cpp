// Build-time generator: constructs the unit linked into this executable, takes its declaration
// and writes modelDescription.xml. Linked once per FMU by dieselmpc_add_fmu().
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>

#include "dieselmpc/fmu/export_unit.hpp"
#include "dieselmpc/md/from_unit.hpp"
#include "dieselmpc/md/model_description.hpp"

namespace {

int usage(const char* argv0) {
  std::cerr << "usage: " << argv0
            << " --model-name NAME --model-identifier ID --out modelDescription.xml"
               " [--resources DIR]\n";
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::string model_name, model_identifier, out, resources;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 >= argc) return usage(argv[0]);
    if (a == "--model-name") model_name = argv[++i];
    else if (a == "--model-identifier") model_identifier = argv[++i];
    else if (a == "--out") out = argv[++i];
    else if (a == "--resources") resources = argv[++i];
    else return usage(argv[0]);
  }
  if (model_name.empty() || model_identifier.empty() || out.empty()) return usage(argv[0]);
  try {
    dieselmpc::fmu::Logger silent;
    dieselmpc::fmu::UnitContext ctx;
    ctx.resource_dir = resources;
    ctx.logger = &silent;
    ctx.instance_name = "modelDescription-generator";
    auto unit = dieselmpc::fmu::create_unit(ctx);
    const auto info = unit->model_info();
    if (info.model_identifier != model_identifier)
      throw std::runtime_error("the unit's ModelInfo says modelIdentifier '" +
                               info.model_identifier + "' but dieselmpc_add_fmu() was called with '" +
                               model_identifier + "'");
    if (info.model_name != model_name)
      throw std::runtime_error("the unit's ModelInfo says modelName '" + info.model_name +
                               "' but dieselmpc_add_fmu() was called with NAME '" + model_name + "'");
    dieselmpc::fmu::Declaration decl;
    unit->declare(decl);
    decl.finalize();
    const auto md = dieselmpc::md::from_unit(info, decl, dieselmpc::md::utc_now_xs());
    const auto findings = dieselmpc::md::check_semantics(md);
    if (!findings.empty()) std::cerr << dieselmpc::md::format_findings(findings);
    if (dieselmpc::md::has_errors(findings))
      throw std::runtime_error("the generated model description violates FMI 2.0 (see above)");
    const std::filesystem::path tmp = out + ".tmp";
    {
      std::ofstream f(tmp, std::ios::binary);
      f << dieselmpc::md::write_xml(md);
      if (!f) throw std::runtime_error("cannot write " + tmp.string());
    }
    std::filesystem::rename(tmp, out);
  } catch (const std::exception& e) {
    std::cerr << "modelDescription generator (" << model_name << "): error: " << e.what() << '\n';
    return 1;
  }
  return 0;
}
