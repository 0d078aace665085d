#pragma once
//! \file preview.h
//! Software rendering of meshes into PNG contact sheets for QA thumbnails:
//! no GPU, no display. Each sheet cell shows one frame; a cell may hold
//! several meshes side by side (source and target).

#include <cstdint>
#include <string>
#include <vector>

#include "dtx/mesh.h"

namespace dtx {

struct Image {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> rgb;  //!< width*height*3 bytes, row-major, top row first
};

struct SheetOptions {
  int cell_width = 320;   //!< pixels per mesh panel
  int cell_height = 240;
  int columns = 0;        //!< cells per row; 0 = about square
  //! View direction, y up: azimuth about y from +z towards +x, elevation
  //! above the horizon. auto_view (default) looks along the horizontal axis
  //! in which the first panel's meshes (all frames) are thinnest, turned by
  //! azimuth_deg, so the silhouette and the motion read best.
  bool auto_view = true;
  double azimuth_deg = 20.0;
  double elevation_deg = 15.0;
};

//! One cell of the sheet: meshes drawn side by side (left to right), and a
//! label drawn in the cell's corner (digits, letters, '-', '.', ':' and space).
struct SheetCell {
  std::vector<const TriMesh*> meshes;
  std::string label;
};

//! Renders the cells as a grid. Panel k of every cell shares one camera,
//! fitted to the union of the panel-k meshes over all cells, so motion
//! between frames stays visible. Shading: two-sided Lambert with a key and a
//! fill light, per-face normals.
Image render_sheet(const std::vector<SheetCell>& cells, const SheetOptions& options = {});

//! Encodes as PNG (libpng) and writes atomically. \throw WriteError
void write_png(const std::string& path, const Image& image);

}  // namespace dtx
