/// @file render/figure.h
/// Figures made of rendered panels: a grid of equally sized images with a title, a label
/// above each column and one left of each row, on white (the report's Figure 1).
#pragma once
#include <string>
#include <vector>

#include "render/image.h"

namespace flipsim::render {

struct Rect {
    int x = 0, y = 0, w = 0, h = 0;
};

/// Where everything goes; text boxes are the extent draw_text covers.
struct FigureLayout {
    int width = 0, height = 0, text_scale = 1;
    Rect title;
    std::vector<Rect> column_labels, row_labels;
    std::vector<std::vector<Rect>> panels;  ///< [row][column]
};

FigureLayout figure_layout(int panel_width, int panel_height, const std::vector<std::string>& column_labels,
                           const std::vector<std::string>& row_labels, const std::string& title);

/// panels[row][column], all of one size, as many rows as row_labels and columns as
/// column_labels; throws std::invalid_argument otherwise.
Image compose_figure(const std::vector<std::vector<Image>>& panels, const std::vector<std::string>& column_labels,
                     const std::vector<std::string>& row_labels, const std::string& title);

inline constexpr Rgb8 kFigureBackground{255, 255, 255};
inline constexpr Rgb8 kFigureText{25, 25, 30};

}  // namespace flipsim::render
