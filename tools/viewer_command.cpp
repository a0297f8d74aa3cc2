// soffit viewer BASE.dzi -o DIR: the mosaic viewer (tools/viewer/viewer_page.h) for any Deep
// Zoom pyramid, with further pyramids as toggled layers; `--gsd-mm` sets the scale bar.
// `soffit mosaic` writes the same page for its own outputs, with the image footprints and
// the canvas's plane coordinates.
#include <filesystem>
#include <memory>
#include <regex>
#include <string>
#include <vector>

#include "io/atomic_file.h"
#include "tools/command_util.h"
#include "tools/commands.h"
#include "tools/viewer/viewer_page.h"

namespace soffit {
namespace {

namespace fs = std::filesystem;

struct ViewerArgs {
  std::string base;
  std::vector<std::string> layers;  // LABEL=PATH.dzi
  double gsd_mm = 0;
  std::string output;
};

std::string Attribute(const std::string& xml, const std::string& name, const fs::path& file) {
  const std::regex re(name + "\\s*=\\s*\"([^\"]*)\"");
  std::smatch m;
  if (!std::regex_search(xml, m, re)) {
    throw StatusError(Status::Invalid(file.string() + ": " + name + ": missing from the descriptor"));
  }
  return m[1];
}

ViewerLayer LayerOf(const fs::path& dzi, const std::string& id, const std::string& label,
                    const fs::path& page_dir) {
  const std::string xml = ValueOrThrow(ReadSmallFile(dzi));
  ViewerLayer l;
  l.id = id;
  l.label = label;
  try {
    l.tile_size = std::stoi(Attribute(xml, "TileSize", dzi));
    l.overlap = std::stoi(Attribute(xml, "Overlap", dzi));
    l.width = std::stoll(Attribute(xml, "Width", dzi));
    l.height = std::stoll(Attribute(xml, "Height", dzi));
  } catch (const std::logic_error&) {
    throw StatusError(Status::Invalid(dzi.string() + ": not a Deep Zoom descriptor (sizes)"));
  }
  l.format = Attribute(xml, "Format", dzi);
  const fs::path files = dzi.parent_path() / (dzi.stem().string() + "_files");
  l.files_url = fs::relative(fs::absolute(files), fs::absolute(page_dir)).generic_string() + "/";
  return l;
}

void RunViewer(const ViewerArgs& args) {
  const fs::path dir(args.output);
  ViewerPage page;
  page.title = fs::path(args.base).stem().string();
  page.gsd_mm = args.gsd_mm > 0 ? args.gsd_mm : 1.0;
  page.layers.push_back(LayerOf(args.base, "mosaic", "Mosaic", dir));
  int n = 0;
  for (const std::string& spec : args.layers) {
    const size_t eq = spec.find('=');
    if (eq == std::string::npos || eq == 0) {
      throw StatusError(Status::Invalid("--layer: expected LABEL=PATH.dzi, got '" + spec + "'"));
    }
    ViewerLayer l = LayerOf(spec.substr(eq + 1), "layer" + std::to_string(++n), spec.substr(0, eq), dir);
    l.visible = false;
    l.opacity = 0.8;
    page.layers.push_back(l);
  }
  ThrowIfError(WriteViewer(page, dir, ValueOrThrow(FindOpenSeadragon())));
  std::printf("%s\n", (dir / "index.html").string().c_str());
}

}  // namespace

void AddViewerCommand(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<ViewerArgs>();
  CLI::App* cmd = app.add_subcommand("viewer", "Write the mosaic viewer page for Deep Zoom pyramids");
  cmd->add_option("base", args->base, "The base layer's NAME.dzi")->required();
  cmd->add_option("--layer", args->layers, "A further layer as LABEL=PATH.dzi (repeatable)");
  cmd->add_option("--gsd-mm", args->gsd_mm, "Millimetres per pixel of the base layer");
  cmd->add_option("-o,--output", args->output, "Folder for index.html")->required();
  cmd->callback([args, exit_code] {
    RunViewer(*args);
    *exit_code = 0;
  });
}

}  // namespace soffit
