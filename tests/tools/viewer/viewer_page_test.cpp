// The viewer page: inline tile sources (no XML request from file://), layers and overlays in
// the page's data, escaping, and OpenSeadragon copied next to it.
#include "tools/viewer/viewer_page.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace soffit {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;

ViewerPage Page() {
  ViewerPage p;
  p.title = "Bridge <A> & B";
  p.gsd_mm = 0.5;
  p.u_min_m = -1.25;
  p.v_min_m = 0.5;
  p.layers.push_back({"mosaic", "Mosaic", "../mosaic_files/", 5000, 3000, 254, 1, "jpeg", 1, true});
  p.layers.push_back({"cracks", "Cracks", "../cracks_files/", 5000, 3000, 254, 1, "png", 0.8, false});
  p.footprints.push_back({0, 1, "images/a</script>.jpg", {{0, 0}, {100, 0}, {100, 50}, {0, 50}}});
  return p;
}

TEST(ViewerPageTest, TileSourcesAreInlineAndDataEscaped) {
  const std::string html = ViewerHtml(Page());
  EXPECT_THAT(html, HasSubstr("\"url\":\"../mosaic_files/\""));
  EXPECT_THAT(html, HasSubstr("\"format\":\"png\""));
  EXPECT_THAT(html, Not(HasSubstr(".dzi")));  // no XML descriptor is ever requested
  EXPECT_THAT(html, HasSubstr("<title>Bridge &lt;A&gt; &amp; B</title>"));
  EXPECT_THAT(html, HasSubstr("a<\\/script>.jpg"));  // cannot end the data script early
  EXPECT_THAT(html, Not(HasSubstr("a</script>.jpg")));
  EXPECT_THAT(html, HasSubstr("openseadragon/openseadragon.min.js"));
  EXPECT_THAT(html, HasSubstr("\"gsd_mm\":0.5"));
}

TEST(ViewerPageTest, WritesThePageAndCopiesOpenSeadragon) {
  const fs::path dir = fs::path(::testing::TempDir()) / ("soffit_viewer_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const fs::path osd = dir / "osd";
  fs::create_directories(osd / "images");
  std::ofstream(osd / "openseadragon.min.js") << "// stand-in\n";
  std::ofstream(osd / "images" / "home_rest.png") << "png";
  ASSERT_TRUE(WriteViewer(Page(), dir / "viewer", osd).ok());
  EXPECT_TRUE(fs::exists(dir / "viewer" / "index.html"));
  EXPECT_TRUE(fs::exists(dir / "viewer" / "openseadragon" / "openseadragon.min.js"));
  EXPECT_TRUE(fs::exists(dir / "viewer" / "openseadragon" / "images" / "home_rest.png"));

  const Status missing = WriteViewer(Page(), dir / "viewer2", dir / "nowhere");
  EXPECT_FALSE(missing.ok());
  EXPECT_THAT(missing.message(), HasSubstr("openseadragon.min.js"));
  fs::remove_all(dir);
}

TEST(ViewerPageTest, FindsTheInstalledOpenSeadragonOrSaysHowToInstallIt) {
  const Result<fs::path> found = FindOpenSeadragon();
  if (found.ok()) {
    EXPECT_TRUE(fs::exists(*found / "openseadragon.min.js"));
  } else {
    EXPECT_THAT(found.status().message(), HasSubstr("quickstart"));
  }
}

}  // namespace
}  // namespace soffit
