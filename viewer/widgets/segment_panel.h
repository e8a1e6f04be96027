#pragma once
// The segment panel (issue 8, TR §7): the open series' segments, a row each with a check box
// (shown or hidden), a colour swatch, the name, the label id and an opacity slider; double-click a
// row to navigate to it. The panel only shows a SegmentsState and asks for changes by its signals:
// the main window changes its ViewState and hands the result back to setSegments, so the mouse
// and the script's commands take one path.
#include <vector>

#include <QColor>
#include <QWidget>

#include "state/view_state.h"

class QCheckBox;
class QPushButton;
class QTreeWidget;
class QTreeWidgetItem;

namespace vx::viewer {

class SegmentPanel : public QWidget {
    Q_OBJECT
public:
    explicit SegmentPanel(QWidget* parent = nullptr);

    /// Shows `segments`: the rows are rebuilt for another set of labels, else updated in place
    /// (so a slider being dragged keeps its grip).
    void setSegments(const SegmentsState& segments);
    /// The row of `label`, null when there is none; for tests.
    QTreeWidgetItem* rowOf(int label) const;
    QTreeWidget* list() const { return mList; }

    enum Column { kName = 0, kLabel = 1, kOpacity = 2 };

signals:
    void visibilityToggled(int label, bool visible);
    /// `dragging` while the slider is held; its release sends the final value with false.
    void opacityChanged(int label, double opacity, bool dragging);
    void colourChosen(int label, QColor colour);
    void colourBySegmentToggled(bool on);
    void navigateRequested(int label);
    void showAllRequested();

private:
    int currentLabel() const;  ///< the selected row's label, −1 for none

    QTreeWidget* mList = nullptr;
    QCheckBox* mColourCheck = nullptr;
    QPushButton* mColourButton = nullptr;
    QPushButton* mNavigateButton = nullptr;
    std::vector<int> mLabels;  ///< the rows' labels, in order
};

}  // namespace vx::viewer
