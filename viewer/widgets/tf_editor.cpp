#include "tf_editor.h"

#include <algorithm>
#include <cmath>

#include <QMouseEvent>
#include <QPainter>
#include <QPainterPath>

namespace vx::viewer {

namespace {
constexpr double kPickRadiusPx = 7.0;
}

TfEditor::TfEditor(QWidget* parent) : QWidget(parent) {
    setMouseTracking(false);
    setSizePolicy(QSizePolicy::Expanding, QSizePolicy::Preferred);
    setTransferFunction(TransferFunction({{-1024, 0, 0, 0, 0}, {3071, 0.5, 0.5, 0.5, 0.5}}));
}

void TfEditor::setValueRange(double lo, double hi) {
    if (!(hi > lo)) hi = lo + 1;
    mLo = lo;
    mHi = hi;
    update();
}

void TfEditor::setHistogram(std::vector<double> edges, std::vector<double> counts) {
    if (edges.size() != counts.size() + 1) counts.clear();
    mEdges = std::move(edges);
    mCounts = std::move(counts);
    update();
}

void TfEditor::setTransferFunction(const TransferFunction& tf) {
    mPoints.clear();
    for (const TfPoint& p : tf.points()) {
        // Un-premultiply; a transparent point keeps white, which it shows when raised.
        const double inv = p.a > 0 ? 1.0 / p.a : 0.0;
        Point q{p.x, p.a, p.a > 0 ? p.r * inv : 1.0, p.a > 0 ? p.g * inv : 1.0, p.a > 0 ? p.b * inv : 1.0};
        q.r = std::clamp(q.r, 0.0, 1.0);
        q.g = std::clamp(q.g, 0.0, 1.0);
        q.b = std::clamp(q.b, 0.0, 1.0);
        mPoints.push_back(q);
    }
    mUnitDistance = tf.unitDistance();
    mName = tf.name();
    mSelected = -1;
    update();
}

TransferFunction TfEditor::transferFunction() const {
    std::vector<TfPoint> pts;
    for (const Point& p : mPoints) pts.push_back({p.x, p.a, p.r * p.a, p.g * p.a, p.b * p.a});
    return TransferFunction(std::move(pts), mUnitDistance, mName);
}

void TfEditor::setSelectedColour(const QColor& c) {
    if (mSelected < 0 || !c.isValid()) return;
    Point& p = mPoints[std::size_t(mSelected)];
    p.r = c.redF();
    p.g = c.greenF();
    p.b = c.blueF();
    update();
    emit edited(false);
}

QColor TfEditor::selectedColour() const {
    if (mSelected < 0) return {};
    const Point& p = mPoints[std::size_t(mSelected)];
    return QColor::fromRgbF(p.r, p.g, p.b);
}

QRectF TfEditor::plotRect() const { return QRectF(8, 6, width() - 16, height() - 24); }

QPointF TfEditor::toScreen(double x, double a) const {
    const QRectF r = plotRect();
    return {r.left() + (x - mLo) / (mHi - mLo) * r.width(), r.bottom() - a * r.height()};
}

double TfEditor::valueAt(double px) const {
    const QRectF r = plotRect();
    return mLo + (px - r.left()) / r.width() * (mHi - mLo);
}

double TfEditor::opacityAt(double py) const {
    const QRectF r = plotRect();
    return std::clamp((r.bottom() - py) / r.height(), 0.0, 1.0);
}

int TfEditor::pointNear(const QPointF& pos) const {
    int best = -1;
    double bestD = kPickRadiusPx;
    for (std::size_t i = 0; i < mPoints.size(); ++i) {
        const QPointF s = toScreen(mPoints[i].x, mPoints[i].a);
        const double d = std::hypot(s.x() - pos.x(), s.y() - pos.y());
        if (d <= bestD) {
            bestD = d;
            best = int(i);
        }
    }
    return best;
}

void TfEditor::paintEvent(QPaintEvent*) {
    QPainter painter(this);
    painter.setRenderHint(QPainter::Antialiasing);
    painter.fillRect(rect(), QColor(30, 30, 34));
    const QRectF r = plotRect();
    painter.fillRect(r, QColor(18, 18, 20));
    // The value axis: ticks every 500 (HU for CT) or a tenth of the range otherwise.
    painter.setPen(QColor(70, 70, 78));
    const double span = mHi - mLo;
    const double tick = span > 2000 ? 500 : std::pow(10.0, std::floor(std::log10(span / 4)));
    for (double v = std::ceil(mLo / tick) * tick; v <= mHi; v += tick) {
        const double x = toScreen(v, 0).x();
        painter.drawLine(QPointF(x, r.top()), QPointF(x, r.bottom()));
        painter.drawText(QPointF(x + 2, height() - 4), QString::number(v));
    }
    // The histogram, log scale over four decades: air and soft tissue outnumber bone by far.
    if (!mCounts.empty()) {
        const double top = *std::max_element(mCounts.begin(), mCounts.end());
        if (top > 0) {
            constexpr double kDecades = 1e4;
            for (std::size_t k = 0; k < mCounts.size(); ++k) {
                const double h = std::log1p(std::max(mCounts[k], 0.0) / top * kDecades) / std::log1p(kDecades);
                const QPointF a = toScreen(mEdges[k], h), b = toScreen(mEdges[k + 1], 0);
                painter.fillRect(QRectF(a, b), QColor(80, 90, 110));
            }
        }
    }
    if (mPoints.empty()) return;
    // The colour the function gives each value, under its opacity curve.
    QPainterPath curve;
    QPainterPath area;
    std::vector<QPointF> screen;
    screen.push_back(toScreen(mLo, mPoints.front().a));
    for (const Point& p : mPoints) screen.push_back(toScreen(p.x, p.a));
    screen.push_back(toScreen(mHi, mPoints.back().a));
    curve.moveTo(screen.front());
    for (const QPointF& s : screen) curve.lineTo(s);
    area = curve;
    area.lineTo(toScreen(mHi, 0));
    area.lineTo(toScreen(mLo, 0));
    area.closeSubpath();
    QLinearGradient gradient(r.left(), 0, r.right(), 0);
    for (const Point& p : mPoints) {
        const double t = std::clamp((p.x - mLo) / (mHi - mLo), 0.0, 1.0);
        gradient.setColorAt(t, QColor::fromRgbF(p.r, p.g, p.b, 0.35 + 0.5 * p.a));
    }
    painter.fillPath(area, gradient);
    painter.setPen(QPen(QColor(230, 230, 230), 1.5));
    painter.drawPath(curve);
    for (std::size_t i = 0; i < mPoints.size(); ++i) {
        const Point& p = mPoints[i];
        painter.setBrush(QColor::fromRgbF(p.r, p.g, p.b));
        painter.setPen(QPen(int(i) == mSelected ? QColor(255, 200, 40) : QColor(240, 240, 240), int(i) == mSelected ? 2.5 : 1.0));
        painter.drawEllipse(toScreen(p.x, p.a), 5, 5);
    }
}

void TfEditor::mousePressEvent(QMouseEvent* e) {
    const int hit = pointNear(e->pos());
    if (e->button() == Qt::RightButton) {
        if (hit >= 0 && mPoints.size() > 2) {
            mPoints.erase(mPoints.begin() + hit);
            mSelected = -1;
            update();
            emit edited(false);
        }
        return;
    }
    mSelected = hit;
    mDragging = hit >= 0 && e->button() == Qt::LeftButton;
    update();
}

void TfEditor::mouseMoveEvent(QMouseEvent* e) {
    if (!mDragging || mSelected < 0) return;
    Point& p = mPoints[std::size_t(mSelected)];
    // Keep the points sorted: a point moves between its neighbours (it may meet one: a step).
    const std::size_t i = std::size_t(mSelected);
    const double lo = i > 0 ? mPoints[i - 1].x : std::min(mLo, p.x);
    const double hi = i + 1 < mPoints.size() ? mPoints[i + 1].x : std::max(mHi, p.x);
    p.x = std::clamp(valueAt(e->pos().x()), lo, hi);
    p.a = opacityAt(e->pos().y());
    update();
    emit edited(true);
}

void TfEditor::mouseReleaseEvent(QMouseEvent*) {
    if (mDragging) {
        mDragging = false;
        emit edited(false);
    }
}

void TfEditor::mouseDoubleClickEvent(QMouseEvent* e) {
    if (pointNear(e->pos()) >= 0) return;
    const double x = std::clamp(valueAt(e->pos().x()), mLo, mHi);
    const TransferFunction tf = transferFunction();
    const Vec4d c = tf.evaluate(x);
    const double a = opacityAt(e->pos().y());
    const double inv = c.w > 0 ? 1.0 / c.w : 0.0;
    Point p{x, a, c.w > 0 ? c.x * inv : 1.0, c.w > 0 ? c.y * inv : 1.0, c.w > 0 ? c.z * inv : 1.0};
    p.r = std::clamp(p.r, 0.0, 1.0);
    p.g = std::clamp(p.g, 0.0, 1.0);
    p.b = std::clamp(p.b, 0.0, 1.0);
    auto at = std::upper_bound(mPoints.begin(), mPoints.end(), x, [](double v, const Point& q) { return v < q.x; });
    mSelected = int(at - mPoints.begin());
    mPoints.insert(at, p);
    update();
    emit edited(false);
}

}  // namespace vx::viewer
