#include "render/figure.h"

#include <algorithm>
#include <stdexcept>

namespace flipsim::render {

FigureLayout figure_layout(int panel_width, int panel_height, const std::vector<std::string>& column_labels,
                           const std::vector<std::string>& row_labels, const std::string& title) {
    FigureLayout L;
    // Text grows with the panels: 3 pixels per font unit for 640-pixel-wide panels.
    L.text_scale = std::max(1, panel_width / 200);
    const int s = L.text_scale, gap = std::max(4, panel_width / 64);
    auto box = [&](const std::string& text) {
        Rect r;
        text_size(text, s, r.w, r.h);
        return r;
    };
    int top = gap;
    if (!title.empty()) {
        L.title = box(title);
        top += L.title.h + gap;
    }
    int label_w = 0, label_h = 0;
    for (const std::string& t : row_labels) label_w = std::max(label_w, box(t).w);
    for (const std::string& t : column_labels) label_h = std::max(label_h, box(t).h);
    const int left = gap + (label_w > 0 ? label_w + gap : 0);
    const int panels_top = top + (label_h > 0 ? label_h + gap : 0);
    const int cols = int(column_labels.size()), rows = int(row_labels.size());
    L.width = left + cols * (panel_width + gap);
    L.height = panels_top + rows * (panel_height + gap);
    if (!title.empty()) {
        L.title.x = (L.width - L.title.w) / 2;
        L.title.y = gap;
    }
    L.panels.assign(size_t(rows), std::vector<Rect>(size_t(cols)));
    for (int r = 0; r < rows; ++r)
        for (int c = 0; c < cols; ++c)
            L.panels[size_t(r)][size_t(c)] = {left + c * (panel_width + gap), panels_top + r * (panel_height + gap), panel_width, panel_height};
    for (int c = 0; c < cols; ++c) {
        Rect b = box(column_labels[size_t(c)]);
        b.x = left + c * (panel_width + gap) + (panel_width - b.w) / 2;
        b.y = top;
        L.column_labels.push_back(b);
    }
    for (int r = 0; r < rows; ++r) {
        Rect b = box(row_labels[size_t(r)]);
        b.x = gap + (label_w - b.w);  // right-aligned against the panels
        b.y = panels_top + r * (panel_height + gap) + (panel_height - b.h) / 2;
        L.row_labels.push_back(b);
    }
    return L;
}

Image compose_figure(const std::vector<std::vector<Image>>& panels, const std::vector<std::string>& column_labels,
                     const std::vector<std::string>& row_labels, const std::string& title) {
    if (panels.size() != row_labels.size() || panels.empty())
        throw std::invalid_argument("compose_figure: one row of panels per row label");
    const int pw = panels[0].empty() ? 0 : panels[0][0].width, ph = panels[0].empty() ? 0 : panels[0][0].height;
    for (const auto& row : panels) {
        if (row.size() != column_labels.size()) throw std::invalid_argument("compose_figure: one panel per column label in each row");
        for (const Image& p : row)
            if (p.width != pw || p.height != ph) throw std::invalid_argument("compose_figure: panels of different sizes");
    }
    const FigureLayout L = figure_layout(pw, ph, column_labels, row_labels, title);
    Image fig(L.width, L.height, kFigureBackground);
    for (size_t r = 0; r < panels.size(); ++r)
        for (size_t c = 0; c < panels[r].size(); ++c) blit(fig, panels[r][c], L.panels[r][c].x, L.panels[r][c].y);
    if (!title.empty()) draw_text(fig, L.title.x, L.title.y, title, L.text_scale, kFigureText);
    for (size_t c = 0; c < column_labels.size(); ++c)
        draw_text(fig, L.column_labels[c].x, L.column_labels[c].y, column_labels[c], L.text_scale, kFigureText);
    for (size_t r = 0; r < row_labels.size(); ++r)
        draw_text(fig, L.row_labels[r].x, L.row_labels[r].y, row_labels[r], L.text_scale, kFigureText);
    return fig;
}

}  // namespace flipsim::render
