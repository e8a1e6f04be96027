#include "segment_panel.h"

#include <cmath>

#include <QCheckBox>
#include <QColorDialog>
#include <QHBoxLayout>
#include <QHeaderView>
#include <QLabel>
#include <QPainter>
#include <QPixmap>
#include <QPushButton>
#include <QSignalBlocker>
#include <QSlider>
#include <QTreeWidget>
#include <QVBoxLayout>

namespace vx::viewer {

namespace {

constexpr int kSliderSteps = 100;

QColor toQColor(const Vec3d& rgb) { return QColor::fromRgbF(rgb.x, rgb.y, rgb.z); }

QIcon swatch(const Vec3d& rgb) {
    QPixmap p(14, 14);
    p.fill(toQColor(rgb));
    QPainter painter(&p);
    painter.setPen(QColor(40, 40, 40));
    painter.drawRect(0, 0, p.width() - 1, p.height() - 1);
    return QIcon(p);
}

}  // namespace

SegmentPanel::SegmentPanel(QWidget* parent) : QWidget(parent) {
    auto* layout = new QVBoxLayout(this);
    mList = new QTreeWidget;
    mList->setObjectName("segmentList");
    mList->setHeaderLabels({"Segment", "ID", "Opacity"});
    mList->setRootIsDecorated(false);
    mList->setUniformRowHeights(true);
    mList->header()->setStretchLastSection(false);
    mList->header()->setSectionResizeMode(kName, QHeaderView::Stretch);
    mList->header()->setSectionResizeMode(kLabel, QHeaderView::ResizeToContents);
    mList->header()->setSectionResizeMode(kOpacity, QHeaderView::Fixed);
    mList->header()->resizeSection(kOpacity, 76);
    layout->addWidget(mList, 1);

    mColourCheck = new QCheckBox("Colour by segment");
    mColourCheck->setToolTip("Each segment in its own colour (else the transfer function's)");
    layout->addWidget(mColourCheck);
    auto* buttons = new QHBoxLayout;
    mColourButton = new QPushButton("Colour…");
    mNavigateButton = new QPushButton("Navigate");
    mNavigateButton->setToolTip(
        "Frame the selected segment, cut away what lies in front of it and "
        "fade the others (or double-click its row)");
    auto* showAll = new QPushButton("Show all");
    showAll->setToolTip("Every segment shown, the background too, none in focus");
    buttons->addWidget(mColourButton);
    buttons->addWidget(mNavigateButton);
    buttons->addWidget(showAll);
    layout->addLayout(buttons);
    auto* hint = new QLabel("Double-click a segment to navigate to it.");
    hint->setWordWrap(true);
    layout->addWidget(hint);

    connect(mList, &QTreeWidget::itemChanged, this, [this](QTreeWidgetItem* item, int column) {
        if (column != kName) return;
        emit visibilityToggled(item->data(kName, Qt::UserRole).toInt(),
                               item->checkState(kName) == Qt::Checked);
    });
    connect(mList, &QTreeWidget::itemDoubleClicked, this, [this](QTreeWidgetItem* item, int) {
        const int label = item->data(kName, Qt::UserRole).toInt();
        if (label != 0) emit navigateRequested(label);  // the background is no place to go
    });
    connect(mList, &QTreeWidget::currentItemChanged, this, [this] {
        const bool segment = currentLabel() > 0;
        mColourButton->setEnabled(segment);
        mNavigateButton->setEnabled(segment);
    });
    connect(mColourCheck, &QCheckBox::toggled, this, &SegmentPanel::colourBySegmentToggled);
    connect(mNavigateButton, &QPushButton::clicked, this, [this] {
        if (currentLabel() > 0) emit navigateRequested(currentLabel());
    });
    connect(showAll, &QPushButton::clicked, this, &SegmentPanel::showAllRequested);
    connect(mColourButton, &QPushButton::clicked, this, [this] {
        const int label = currentLabel();
        QTreeWidgetItem* item = rowOf(label);
        if (label <= 0 || !item) return;
        const QColor start = item->data(kLabel, Qt::UserRole).value<QColor>();
        const QColor c = QColorDialog::getColor(start, this, "Segment colour");
        if (c.isValid()) emit colourChosen(label, c);
    });
    mColourButton->setEnabled(false);
    mNavigateButton->setEnabled(false);
}

int SegmentPanel::currentLabel() const {
    const QTreeWidgetItem* item = mList->currentItem();
    return item ? item->data(kName, Qt::UserRole).toInt() : -1;
}

QTreeWidgetItem* SegmentPanel::rowOf(int label) const {
    for (std::size_t i = 0; i < mLabels.size(); ++i)
        if (mLabels[i] == label) return mList->topLevelItem(int(i));
    return nullptr;
}

void SegmentPanel::setSegments(const SegmentsState& segments) {
    const QSignalBlocker blockList(mList);
    const QSignalBlocker blockCheck(mColourCheck);
    mColourCheck->setChecked(segments.colourBySegment);
    std::vector<int> labels;
    for (const SegmentLook& l : segments.looks) labels.push_back(l.label);
    if (labels != mLabels) {
        mList->clear();
        mLabels = labels;
        for (const SegmentLook& l : segments.looks) {
            auto* item = new QTreeWidgetItem(mList);
            item->setFlags(item->flags() | Qt::ItemIsUserCheckable);
            item->setData(kName, Qt::UserRole, l.label);
            item->setText(kLabel, QString::number(l.label));
            item->setTextAlignment(kLabel, Qt::AlignRight | Qt::AlignVCenter);
            auto* slider = new QSlider(Qt::Horizontal);
            slider->setRange(0, kSliderSteps);
            slider->setToolTip("Opacity of " + QString::fromStdString(l.name));
            const int label = l.label;
            connect(slider, &QSlider::valueChanged, this, [this, label, slider](int v) {
                emit opacityChanged(label, double(v) / kSliderSteps, slider->isSliderDown());
            });
            connect(slider, &QSlider::sliderReleased, this, [this, label, slider] {
                emit opacityChanged(label, double(slider->value()) / kSliderSteps, false);
            });
            mList->setItemWidget(item, kOpacity, slider);
        }
    }
    for (std::size_t i = 0; i < segments.looks.size(); ++i) {
        const SegmentLook& l = segments.looks[i];
        QTreeWidgetItem* item = mList->topLevelItem(int(i));
        item->setText(kName, QString::fromStdString(l.name));
        item->setIcon(kName, swatch(l.colour));
        item->setData(kLabel, Qt::UserRole, toQColor(l.colour));
        item->setCheckState(kName, l.visible ? Qt::Checked : Qt::Unchecked);
        QFont font = item->font(kName);
        font.setBold(l.label == segments.focus);
        font.setItalic(l.label == 0);
        item->setFont(kName, font);
        QString tip = QString("%1 · label %2").arg(QString::fromStdString(l.name)).arg(l.label);
        if (i > 0) tip += QString(" · %1 voxels").arg(segments.stats[i - 1].voxels);
        if (l.label == segments.focus) tip += " · in focus";
        item->setToolTip(kName, tip);
        auto* slider = static_cast<QSlider*>(mList->itemWidget(item, kOpacity));
        if (!slider->isSliderDown()) {
            const QSignalBlocker blockSlider(slider);
            slider->setValue(int(std::lround(l.opacity * kSliderSteps)));
        }
    }
}

}  // namespace vx::viewer
