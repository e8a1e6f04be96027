#pragma once
// The transfer-function editor: keypoints (value, opacity) drawn over the volume's histogram (log
// scale; the exact counts the server sends, logic/histogram.h), each with its own colour. Drag a point
// to move it (frames follow the drag), double-click to add one, right-click to remove one, Colour…
// to recolour the selected point.
#include <vector>

#include <QWidget>

#include "vx/tf/transfer_function.h"

namespace vx::viewer {

class TfEditor : public QWidget {
    Q_OBJECT
public:
    explicit TfEditor(QWidget* parent = nullptr);

    /// The value axis shown (the volume's range).
    void setValueRange(double lo, double hi);
    /// Bars behind the curve: `counts` of the bins between consecutive `edges`; empty clears them.
    void setHistogram(std::vector<double> edges, std::vector<double> counts);
    bool hasHistogram() const { return !mCounts.empty(); }
    void setTransferFunction(const TransferFunction& tf);
    /// The edited function (colours pre-multiplied, as voxcast.tf/1).
    TransferFunction transferFunction() const;
    int selectedPoint() const { return mSelected; }
    /// Sets the un-premultiplied colour of the selected point.
    void setSelectedColour(const QColor& colour);
    QColor selectedColour() const;

    QSize sizeHint() const override { return {280, 150}; }
    QSize minimumSizeHint() const override { return {200, 100}; }

signals:
    /// The function changed; `dragging` while the mouse button is still down.
    void edited(bool dragging);

protected:
    void paintEvent(QPaintEvent*) override;
    void mousePressEvent(QMouseEvent* e) override;
    void mouseMoveEvent(QMouseEvent* e) override;
    void mouseReleaseEvent(QMouseEvent* e) override;
    void mouseDoubleClickEvent(QMouseEvent* e) override;

private:
    /// A keypoint with its colour un-premultiplied, so dragging α down to 0 and back keeps the colour.
    struct Point {
        double x, a;
        double r, g, b;  ///< in [0, 1]
    };
    QRectF plotRect() const;
    QPointF toScreen(double x, double a) const;
    double valueAt(double px) const;
    double opacityAt(double py) const;
    int pointNear(const QPointF& pos) const;

    std::vector<Point> mPoints;
    std::vector<double> mEdges, mCounts;
    double mUnitDistance = 1.0;
    std::string mName;
    double mLo = -1024, mHi = 3071;
    int mSelected = -1;
    bool mDragging = false;
};

}  // namespace vx::viewer
