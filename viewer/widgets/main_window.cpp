#include "main_window.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include <QCheckBox>
#include <QColorDialog>
#include <QComboBox>
#include <QDockWidget>
#include <QFileDialog>
#include <QFormLayout>
#include <QGroupBox>
#include <QHBoxLayout>
#include <QHeaderView>
#include <QLabel>
#include <QListWidget>
#include <QProgressBar>
#include <QPushButton>
#include <QScrollArea>
#include <QStatusBar>
#include <QTreeWidget>
#include <QVBoxLayout>

#include "logic/histogram.h"
#include "render_view.h"
#include "segment_panel.h"
#include "tf_editor.h"
#include "vx/io/presets.h"

namespace vx::viewer {

namespace {
/// A pause this long in a drag (or after a wheel notch) brings the still frame, ms.
constexpr int kSettleMs = 150;
/// The responsiveness probe's period, ms.
constexpr int kTickMs = 10;

/// Segment commands before `open` say so (rather than that the series has no label map).
void requireSeries(const ViewState& state) {
    if (!state.volume.valid()) throw std::invalid_argument("no series is open");
}

QString planeName(const ClipPlane& p) {
    const Vec3d n = p.normal;
    const char* name = "oblique";
    if (std::abs(n.z) > 0.99) name = n.z > 0 ? "axial (keeps superior)" : "axial (keeps inferior)";
    else if (std::abs(n.y) > 0.99) name = n.y < 0 ? "coronal (keeps anterior)" : "coronal (keeps posterior)";
    else if (std::abs(n.x) > 0.99) name = n.x > 0 ? "sagittal (keeps left)" : "sagittal (keeps right)";
    return QString("%1 at (%2, %3, %4) mm").arg(name).arg(p.origin.x, 0, 'f', 0).arg(p.origin.y, 0, 'f', 0).arg(p.origin.z, 0, 'f', 0);
}
}  // namespace

MainWindow::MainWindow(QWidget* parent) : QMainWindow(parent) {
    setWindowTitle("Voxcast viewer");
    buildUi();
    mSettleTimer.setSingleShot(true);
    mSettleTimer.setInterval(kSettleMs);
    connect(&mSettleTimer, &QTimer::timeout, this, [this] {
        // A pause with the button still down is not a stop: the release brings the still.
        if (mView->isInteracting() || mDragging) return;
        requestStill();
    });
    mTicker.setInterval(kTickMs);
    connect(&mTicker, &QTimer::timeout, this, &MainWindow::tick);
    mSinceTick.start();
    mTicker.start();
}

MainWindow::~MainWindow() = default;

void MainWindow::buildUi() {
    mView = new RenderView(this);
    setCentralWidget(mView);
    connect(mView, &RenderView::cameraChanged, this, &MainWindow::onViewChanged);
    connect(mView, &RenderView::clipPlanesChanged, this, [this](bool interacting) {
        refreshClipList();
        onViewChanged(interacting);
    });

    // Series browser.
    auto* browser = new QWidget;
    auto* bl = new QVBoxLayout(browser);
    mConnectionLabel = new QLabel("not connected");
    mConnectionLabel->setWordWrap(true);
    mSeriesTree = new QTreeWidget;
    mSeriesTree->setHeaderLabels({"Series", "Modality", "Size"});
    mSeriesTree->setRootIsDecorated(false);
    mSeriesTree->header()->setStretchLastSection(false);
    mOpenButton = new QPushButton("Open");
    mOpenProgress = new QProgressBar;
    mOpenProgress->setVisible(false);
    bl->addWidget(mConnectionLabel);
    bl->addWidget(mSeriesTree, 1);
    bl->addWidget(mOpenButton);
    bl->addWidget(mOpenProgress);
    auto openSelected = [this] {
        if (auto* item = mSeriesTree->currentItem()) openSeries(item->data(0, Qt::UserRole).toString().toStdString());
    };
    connect(mOpenButton, &QPushButton::clicked, this, openSelected);
    connect(mSeriesTree, &QTreeWidget::itemDoubleClicked, this, openSelected);
    mBrowserDock = new QDockWidget("Series", this);
    mBrowserDock->setWidget(browser);
    mBrowserDock->setFeatures(QDockWidget::DockWidgetMovable);
    addDockWidget(Qt::RightDockWidgetArea, mBrowserDock);

    // Transfer function, rendering, clip planes.
    auto* panel = new QWidget;
    auto* pl = new QVBoxLayout(panel);
    auto* tfBox = new QGroupBox("Transfer function");
    auto* tl = new QVBoxLayout(tfBox);
    mTfEditor = new TfEditor;
    tl->addWidget(mTfEditor);
    auto* tfRow = new QHBoxLayout;
    mPresetCombo = new QComboBox;
    for (const std::string& name : listPresets()) mPresetCombo->addItem(QString::fromStdString(name));
    auto* colourButton = new QPushButton("Colour…");
    auto* loadButton = new QPushButton("Load…");
    auto* saveButton = new QPushButton("Save…");
    auto* presetRow = new QFormLayout;
    presetRow->addRow("Preset", mPresetCombo);
    tl->addLayout(presetRow);
    tfRow->addWidget(colourButton);
    tfRow->addWidget(loadButton);
    tfRow->addWidget(saveButton);
    tl->addLayout(tfRow);
    pl->addWidget(tfBox);
    connect(mTfEditor, &TfEditor::edited, this, &MainWindow::onTfEdited);
    connect(mPresetCombo, qOverload<int>(&QComboBox::activated), this, [this](int) {
        try {
            applyPreset(mPresetCombo->currentText().toStdString());
        } catch (const std::exception& e) {
            onFailed(e.what());
        }
    });
    connect(colourButton, &QPushButton::clicked, this, [this] {
        if (mTfEditor->selectedPoint() < 0) {
            statusBar()->showMessage("select a keypoint first", 3000);
            return;
        }
        const QColor c = QColorDialog::getColor(mTfEditor->selectedColour(), this, "Keypoint colour");
        if (c.isValid()) mTfEditor->setSelectedColour(c);
    });
    connect(loadButton, &QPushButton::clicked, this, [this] {
        const QString f = QFileDialog::getOpenFileName(this, "Load transfer function", {}, "voxcast.tf/1 (*.json)");
        if (f.isEmpty()) return;
        try {
            applyPreset(f.toStdString());
        } catch (const std::exception& e) {
            onFailed(e.what());
        }
    });
    connect(saveButton, &QPushButton::clicked, this, [this] {
        const QString f = QFileDialog::getSaveFileName(this, "Save transfer function", "tf.json", "voxcast.tf/1 (*.json)");
        if (f.isEmpty()) return;
        try {
            mState.tf.save(f.toStdString());
        } catch (const std::exception& e) {
            onFailed(e.what());
        }
    });

    auto* renderBox = new QGroupBox("Rendering");
    auto* rl = new QFormLayout(renderBox);
    mModeCombo = new QComboBox;
    mModeCombo->addItem("Composite", int(net::Mode::Composite));
    mModeCombo->addItem("Maximum intensity (MIP)", int(net::Mode::Maximum));
    mModeCombo->addItem("Minimum intensity (MinIP)", int(net::Mode::Minimum));
    mModeCombo->addItem("Average intensity", int(net::Mode::Average));
    mShadeCheck = new QCheckBox("Shading");
    mShadeCheck->setChecked(mState.quality.shade);
    mPreintCheck = new QCheckBox("Pre-integration");
    mPreintCheck->setChecked(mState.quality.preintegrate);
    mQualityCombo = new QComboBox;
    mQualityCombo->addItem("Fast (step 1 voxel)", 1.0);
    mQualityCombo->addItem("Standard (step 0.5)", 0.5);
    mQualityCombo->addItem("Fine (step 0.25)", 0.25);
    mQualityCombo->setCurrentIndex(1);
    rl->addRow("Mode", mModeCombo);
    rl->addRow(mShadeCheck);
    rl->addRow(mPreintCheck);
    rl->addRow("Still quality", mQualityCombo);
    auto* overlaysCheck = new QCheckBox("Outline and orientation marker");
    overlaysCheck->setChecked(true);
    rl->addRow(overlaysCheck);
    connect(overlaysCheck, &QCheckBox::toggled, mView, &RenderView::setOverlaysVisible);
    pl->addWidget(renderBox);
    connect(mModeCombo, qOverload<int>(&QComboBox::activated), this,
            [this](int) { setMode(net::Mode(mModeCombo->currentData().toInt())); });
    connect(mShadeCheck, &QCheckBox::toggled, this, [this](bool on) {
        mState.quality.shade = on;
        requestStill();
    });
    connect(mPreintCheck, &QCheckBox::toggled, this, [this](bool on) {
        mState.quality.preintegrate = on;
        requestStill();
    });
    connect(mQualityCombo, qOverload<int>(&QComboBox::activated), this,
            [this](int) { setStillStep(float(mQualityCombo->currentData().toDouble())); });

    auto* clipBox = new QGroupBox("Clip planes");
    auto* cl = new QVBoxLayout(clipBox);
    auto* quick = new QHBoxLayout;
    for (auto [label, axis] : {std::pair{"Axial", QuickPlane::Axial}, std::pair{"Coronal", QuickPlane::Coronal},
                               std::pair{"Sagittal", QuickPlane::Sagittal}}) {
        auto* b = new QPushButton(label);
        quick->addWidget(b);
        const QuickPlane a = axis;
        connect(b, &QPushButton::clicked, this, [this, a] { addQuickPlane(a, 0.5); });
    }
    cl->addLayout(quick);
    mClipList = new QListWidget;
    mClipList->setMaximumHeight(80);
    cl->addWidget(mClipList);
    auto* clipButtons = new QHBoxLayout;
    auto* removeButton = new QPushButton("Remove");
    auto* resetButton = new QPushButton("Reset");
    clipButtons->addWidget(removeButton);
    clipButtons->addWidget(resetButton);
    cl->addLayout(clipButtons);
    pl->addWidget(clipBox);
    pl->addStretch(1);
    connect(mClipList, &QListWidget::itemChanged, this, [this](QListWidgetItem* item) {
        const int i = mClipList->row(item);
        auto planes = mView->clipPlanes();
        if (i < 0 || i >= int(planes.size())) return;
        const bool on = item->checkState() == Qt::Checked;
        if (planes[std::size_t(i)].enabled == on) return;
        planes[std::size_t(i)].enabled = on;
        mView->setClipPlanes(planes);
        requestStill();
    });
    connect(removeButton, &QPushButton::clicked, this, [this] {
        const int i = mClipList->currentRow();
        auto planes = mView->clipPlanes();
        if (i < 0 || i >= int(planes.size())) return;
        planes.erase(planes.begin() + i);
        mView->setClipPlanes(planes);
        refreshClipList();
        requestStill();
    });
    connect(resetButton, &QPushButton::clicked, this, &MainWindow::clearClipPlanes);

    // The panel scrolls rather than forcing a tall window; it shares the right side with the
    // series browser (tabs), so the 3D view keeps most of the window.
    auto* scroll = new QScrollArea;
    scroll->setWidget(panel);
    scroll->setWidgetResizable(true);
    scroll->setHorizontalScrollBarPolicy(Qt::ScrollBarAlwaysOff);
    scroll->setMinimumWidth(std::min(panel->sizeHint().width() + 20, 300));
    scroll->setMaximumWidth(340);
    mPanelDock = new QDockWidget("View", this);
    mPanelDock->setWidget(scroll);
    mPanelDock->setFeatures(QDockWidget::DockWidgetMovable);
    addDockWidget(Qt::RightDockWidgetArea, mPanelDock);
    tabifyDockWidget(mBrowserDock, mPanelDock);
    mBrowserDock->raise();

    // Segments: on the left, beside the view, and only for a series with a label map.
    mSegmentPanel = new SegmentPanel;
    mSegmentDock = new QDockWidget("Segments", this);
    mSegmentDock->setWidget(mSegmentPanel);
    mSegmentDock->setFeatures(QDockWidget::DockWidgetMovable);
    mSegmentDock->setMinimumWidth(240);
    addDockWidget(Qt::LeftDockWidgetArea, mSegmentDock);
    mSegmentDock->setVisible(false);
    // The panel's requests go through the same methods as the script's; errors to the status bar.
    auto guarded = [this](auto&& f) {
        try {
            f();
        } catch (const std::exception& e) {
            onFailed(e.what());
        }
    };
    connect(
        mSegmentPanel, &SegmentPanel::visibilityToggled, this,
        [this, guarded](int label, bool on) { guarded([&] { setSegmentVisible(label, on); }); });
    connect(mSegmentPanel, &SegmentPanel::opacityChanged, this,
            [this, guarded](int label, double opacity, bool dragging) {
                guarded([&] { setSegmentOpacity(label, opacity, dragging); });
            });
    connect(mSegmentPanel, &SegmentPanel::colourChosen, this, [this, guarded](int label, QColor c) {
        guarded([&] { setSegmentColour(label, {c.redF(), c.greenF(), c.blueF()}); });
    });
    connect(mSegmentPanel, &SegmentPanel::colourBySegmentToggled, this,
            [this, guarded](bool on) { guarded([&] { setColourBySegment(on); }); });
    connect(mSegmentPanel, &SegmentPanel::navigateRequested, this,
            [this, guarded](int label) { guarded([&] { navigateToSegment(label); }); });
    connect(mSegmentPanel, &SegmentPanel::showAllRequested, this,
            [this, guarded] { guarded([&] { showAllSegments(); }); });

    mStatusLabel = new QLabel("no frames yet");
    statusBar()->addPermanentWidget(mStatusLabel);
}

void MainWindow::connectTo(const net::ClientOptions& options) {
    mClient = std::make_unique<RenderClient>(options);
    connect(mClient.get(), &RenderClient::connected, this,
            [this](QString description) { mConnectionLabel->setText("Connected to " + description); });
    connect(mClient.get(), &RenderClient::catalogReady, this, &MainWindow::onCatalog);
    connect(mClient.get(), &RenderClient::volumeOpened, this, &MainWindow::onVolumeOpened);
    connect(mClient.get(), &RenderClient::frameReady, this, &MainWindow::onFrame);
    connect(mClient.get(), &RenderClient::loadProgress, this, &MainWindow::onLoadProgress);
    connect(mClient.get(), &RenderClient::failed, this, &MainWindow::onFailed);
    connect(mClient.get(), &RenderClient::navigated, this, &MainWindow::onNavigated);
    mConnectionLabel->setText("Connecting to " + QString::fromStdString(options.address) + "…");
    mClient->connectAndList();
}

void MainWindow::setConnectionNote(const QString& note) { mConnectionLabel->setText(note); }

void MainWindow::onCatalog(std::vector<net::SeriesSummary> series) {
    mCatalog = std::move(series);
    mSeriesTree->clear();
    for (const auto& s : mCatalog) {
        auto* item = new QTreeWidgetItem(mSeriesTree);
        item->setText(0, QString::fromStdString(s.description.empty() ? s.id : s.description));
        item->setToolTip(0, QString::fromStdString(s.id));
        item->setText(1, QString::fromStdString(s.modality));
        item->setText(2, QString("%1×%2×%3").arg(s.dims[0]).arg(s.dims[1]).arg(s.dims[2]));
        item->setData(0, Qt::UserRole, QString::fromStdString(s.id));
    }
    if (!mCatalog.empty()) mSeriesTree->setCurrentItem(mSeriesTree->topLevelItem(0));
    statusBar()->showMessage(QString("%1 series in the catalog").arg(mCatalog.size()), 5000);
    emit catalogReady();
}

bool MainWindow::openSeries(const std::string& idOrUid) {
    if (!mClient) return false;
    const net::SeriesSummary* found = nullptr;
    for (const auto& s : mCatalog)
        if (s.id == idOrUid || (!s.seriesInstanceUid.empty() && s.seriesInstanceUid == idOrUid) ||
            (idOrUid == "*" && !found))
            found = &s;
    if (!found) return false;
    mOpening = true;
    mOpenClock.start();
    mOpenProgress->setRange(0, 0);  // busy until the server's first LoadProgress
    mOpenProgress->setFormat("loading…");
    mOpenProgress->setVisible(true);
    mOpenButton->setEnabled(false);
    statusBar()->showMessage("opening " + QString::fromStdString(found->description.empty() ? found->id : found->description) + "…");
    mClient->openSeries(found->id);
    return true;
}

void MainWindow::onVolumeOpened(net::VolumeMeta meta) {
    mOpening = false;
    mOpenProgress->setVisible(false);
    mOpenButton->setEnabled(true);
    statusBar()->showMessage(QString("opened in %1 s on %2").arg(double(mOpenClock.elapsed()) / 1000.0, 0, 'f', 1)
                                 .arg(QString::fromStdString(meta.device)), 5000);
    mState.volume = VolumeGeometry::fromMeta(meta);
    mState.segments = segmentsOf(meta.segments);
    mSegmentPanel->setSegments(mState.segments);
    mSegmentDock->setVisible(!mState.segments.empty());
    mTfEditor->setValueRange(mState.volume.valueMin, mState.volume.valueMax);
    ValueHistogram histogram = histogramOf(meta);
    mTfEditor->setHistogram(std::move(histogram.edges), std::move(histogram.counts));
    mView->setVolume(mState.volume);
    const QSize size = mView->frameSize();
    mView->setCamera(namedViewCamera(NamedView{}, mState.volume, std::max(1, size.width()), std::max(1, size.height())));
    refreshClipList();
    const std::string preset = mState.volume.modality == "CT" ? "ct-soft-tissue" : "mr-default";
    try {
        applyPreset(preset);
    } catch (const std::exception&) {
        requestStill();  // no such preset installed: the server's default TF
    }
    mPanelDock->raise();
    emit volumeOpened();
}

void MainWindow::onLoadProgress(double fraction, QString stage) {
    if (!mOpening) return;
    constexpr int kSteps = 1000;
    mOpenProgress->setRange(0, kSteps);
    mOpenProgress->setValue(int(std::lround(std::clamp(fraction, 0.0, 1.0) * kSteps)));
    mOpenProgress->setFormat(stage + " (%p %)");
    mOpenProgress->setToolTip(stage);
}

void MainWindow::onFailed(QString what) {
    // A failed Navigate (or a lost connection) answers no navigation: stop waiting for it.
    mPendingNavigation.reset();
    if (mOpening) {
        mOpening = false;
        mOpenProgress->setVisible(false);
        mOpenButton->setEnabled(true);
    }
    statusBar()->showMessage("error: " + what, 10000);
    emit errorOccurred(what);
}

void MainWindow::setNamedView(const NamedView& view) {
    if (!mState.volume.valid()) return;
    const QSize size = mView->frameSize();
    mView->setCamera(namedViewCamera(view, mState.volume, std::max(1, size.width()), std::max(1, size.height())));
    requestStill();
}

void MainWindow::rotate(double dAzimuthDeg, double dElevationDeg) {
    mView->setCamera(rotateCamera(mView->camera(), dAzimuthDeg, dElevationDeg));
    requestStill();
}

void MainWindow::addQuickPlane(QuickPlane axis, double fraction) {
    if (!mState.volume.valid()) return;
    auto planes = mView->clipPlanes();
    if (int(planes.size()) >= kMaxClipPlanes) {
        statusBar()->showMessage(QString("at most %1 clip planes").arg(kMaxClipPlanes), 3000);
        return;
    }
    planes.push_back(quickPlane(axis, fraction, mState.volume));
    mView->setClipPlanes(planes);
    refreshClipList();
    requestStill();
}

void MainWindow::clearClipPlanes() {
    mView->setClipPlanes({});
    refreshClipList();
    requestStill();
}

void MainWindow::applyPreset(const std::string& nameOrPath) {
    const bool isFile = nameOrPath.find('/') != std::string::npos || nameOrPath.ends_with(".json");
    TransferFunction tf = TransferFunction::load(isFile ? std::filesystem::path(nameOrPath) : findPreset(nameOrPath));
    mState.tf = tf;
    ++mState.tfVersion;
    mTfEditor->setTransferFunction(tf);
    const int i = mPresetCombo->findText(QString::fromStdString(nameOrPath));
    if (i >= 0) mPresetCombo->setCurrentIndex(i);
    requestStill();
}

void MainWindow::setMode(net::Mode mode) {
    mState.mode = mode;
    mModeCombo->setCurrentIndex(mModeCombo->findData(int(mode)));
    requestStill();
}

void MainWindow::setShading(bool on) { mShadeCheck->setChecked(on); }  // toggled() asks for the still
void MainWindow::setPreintegration(bool on) { mPreintCheck->setChecked(on); }
void MainWindow::setJitter(bool on) {
    mState.quality.jitter = on;
    requestStill();
}
void MainWindow::setStillStep(float step) {
    mState.quality.stillStep = step;
    requestStill();
}

void MainWindow::setSegmentVisible(int label, bool visible) {
    requireSeries(mState);
    vx::viewer::setSegmentVisible(mState.segments, label, visible);
    onSegmentsEdited(false);
}

void MainWindow::soloSegment(int label) {
    requireSeries(mState);
    vx::viewer::soloSegment(mState.segments, label);
    onSegmentsEdited(false);
}

void MainWindow::showAllSegments() {
    requireSeries(mState);
    vx::viewer::showAllSegments(mState.segments);
    onSegmentsEdited(false);
}

void MainWindow::setSegmentOpacity(int label, double opacity, bool dragging) {
    requireSeries(mState);
    segmentLook(mState.segments, label).opacity = std::clamp(opacity, 0.0, 1.0);
    onSegmentsEdited(dragging);
}

void MainWindow::setSegmentColour(int label, const Vec3d& rgb) {
    requireSeries(mState);
    segmentLook(mState.segments, label).colour = rgb;
    mState.segments.colourBySegment = true;  // a colour picked is a colour to see
    onSegmentsEdited(false);
}

void MainWindow::setColourBySegment(bool on) {
    requireSeries(mState);
    mState.segments.colourBySegment = on;
    onSegmentsEdited(false);
}

bool MainWindow::navigateToSegment(int label) {
    (void)navigationTarget(mState, label);  // throws, with a sentence, for a bad label
    const QSize size = mView->frameSize();
    const int width = std::max(1, size.width()), height = std::max(1, size.height());
    if (mClient && serverNavigates(mClient->serverMinor())) {
        // The server has the label map and the CT: the real occlusion (protocol 1.3).
        mPendingNavigation.emplace(mState.volume.seriesId, label);
        mSettleTimer.stop();
        mClient->navigate(mState.volume.seriesId, label, width, height);
        statusBar()->showMessage("navigating to " + QString::fromStdString(segmentLook(mState.segments, label).name) + "…");
        return true;
    }
    // A server older than 1.3 has no Navigate: navigate here on a label map painted from the
    // segments' bounding boxes (coarser: other boxes occlude, unlabelled tissue does not).
    const Navigation n = navigateTo(mState, label, width, height);
    showNavigation(label, n, "the segments' boxes");
    return false;
}

void MainWindow::onNavigated(const std::string& seriesId, int label, const net::NavigationResult& result) {
    // Only the answer awaited: not one for a series since closed, nor one overtaken by a newer ask.
    if (!mPendingNavigation || mPendingNavigation->first != seriesId || mPendingNavigation->second != label ||
        mState.volume.seriesId != seriesId)
        return;
    mPendingNavigation.reset();
    const Navigation n = navigationFromServer(result);
    try {
        applyNavigation(mState, n);
    } catch (const std::exception& e) {
        onFailed(e.what());
        return;
    }
    showNavigation(label, n, "the server");
}

void MainWindow::showNavigation(int label, const Navigation& n, const char* where) {
    mView->setCamera(mState.camera);
    mView->setClipPlanes(mState.clipPlanes);
    refreshClipList();
    statusBar()->showMessage(
        QString("%1 seen from azimuth %2°, elevation %3° (occlusion %4 mm, by %5)")
            .arg(QString::fromStdString(segmentLook(mState.segments, label).name))
            .arg(n.azimuthDeg, 0, 'f', 0)
            .arg(n.elevationDeg, 0, 'f', 0)
            .arg(n.chosen.occlusion, 0, 'f', 1)
            .arg(where),
        5000);
    onSegmentsEdited(false);
    emit navigated(label);
}

void MainWindow::onSegmentsEdited(bool dragging) {
    mSegmentPanel->setSegments(mState.segments);
    mDragging = dragging;
    onViewChanged(dragging);
}

void MainWindow::onTfEdited(bool dragging) {
    try {
        mState.tf = mTfEditor->transferFunction();
    } catch (const std::exception& e) {
        onFailed(e.what());
        return;
    }
    ++mState.tfVersion;
    mPresetCombo->setCurrentIndex(-1);
    mDragging = dragging;
    onViewChanged(dragging);
}

void MainWindow::onViewChanged(bool /*interacting: the settle timer asks the view itself*/) {
    if (!mState.volume.valid()) return;
    requestFrame(true);
    mSettleTimer.start();  // restarts: the still comes once the user pauses
}

void MainWindow::requestStill() {
    mSettleTimer.stop();
    requestFrame(false);
}

void MainWindow::requestFrame(bool interactive) {
    if (!mClient || !mState.volume.valid()) return;
    const QSize full = mView->frameSize();
    if (full.width() <= 0 || full.height() <= 0) return;
    mState.camera = mView->camera();
    mState.clipPlanes = mView->clipPlanes();
    FrameShape shape;
    if (interactive) {
        const InteractiveChoice c = mPolicy.choose(full.width(), full.height());
        shape = {c.width, c.height, true, c.step};
    } else {
        shape = {full.width(), full.height(), false, mState.quality.stillStep};
    }
    FrameOrder order;
    order.sequence = mSequencer.next();
    try {
        order.request = toRenderRequest(mState, shape, 0);
    } catch (const std::exception& e) {
        onFailed(e.what());
        return;
    }
    order.tf = std::make_shared<const TransferFunction>(mState.tf);
    order.tfVersion = mState.tfVersion;
    if (!order.request.segmentTfs.empty())
        order.segmentTfs = segmentTfPlan(mState.segments, mState.tf).tfs;
    if (!interactive) mLastStillSequence = order.sequence;
    mClient->requestFrame(std::move(order));
}

void MainWindow::onFrame(std::shared_ptr<const Frame> frame) {
    if (frame->interactive)
        mPolicy.record({frame->width, frame->height, frame->step}, frame->latencyMs);
    mFrameStats.record(frame->latencyMs);
    if (!mSequencer.accept(frame->sequence)) {
        ++mStats.staleDropped;  // a newer frame is already on screen
        return;
    }
    mView->showFrame(*frame);
    ++mStats.framesShown;
    if (frame->interactive) {
        ++mStats.interactiveShown;
    } else {
        ++mStats.stillsShown;
        mStats.lastStillLatencyMs = frame->latencyMs;
    }
    mLastFrameNote = QString("%1×%2 %3, step %4, %5").arg(frame->width).arg(frame->height)
                         .arg(frame->interactive ? "JPEG" : "PNG").arg(double(frame->step))
                         .arg(QString::fromStdString(frame->device));
    updateStatus();
    if (!frame->interactive && isSettled()) emit stillShown();
}

bool MainWindow::isSettled() const {
    return mState.volume.valid() && !mPendingNavigation && !mSettleTimer.isActive() && mLastStillSequence != 0 &&
           mLastStillSequence == mSequencer.lastIssued() && mSequencer.lastShown() >= mLastStillSequence;
}

void MainWindow::refreshClipList() {
    const QSignalBlocker block(mClipList);
    mClipList->clear();
    for (const ClipPlane& p : mView->clipPlanes()) {
        auto* item = new QListWidgetItem(planeName(p), mClipList);
        item->setFlags(item->flags() | Qt::ItemIsUserCheckable);
        item->setCheckState(p.enabled ? Qt::Checked : Qt::Unchecked);
    }
}

void MainWindow::updateStatus() {
    mStatusLabel->setText(QString("latency %1 ms · %2 fps · <67 ms %3 % · <100 ms %4 % · %5")
                              .arg(mFrameStats.lastLatencyMs(), 0, 'f', 0)
                              .arg(mFrameStats.framesPerSecond(), 0, 'f', 1)
                              .arg(100.0 * mFrameStats.shareUnder(kGoldMs), 0, 'f', 0)
                              .arg(100.0 * mFrameStats.shareUnder(kSilverMs), 0, 'f', 0)
                              .arg(mLastFrameNote));
}

void MainWindow::tick() {
    const double gapMs = double(mSinceTick.nsecsElapsed()) / 1e6;
    mSinceTick.restart();
    // Only gaps spent wholly waiting for frames count: the work that asked for a frame (a first
    // VTK render compiles its shaders) happened before the wait began.
    const bool waiting = mClient && mClient->framesOutstanding() > 0;
    if (waiting && mWasWaiting) {
        mStats.waitingMs += gapMs;
        mStats.maxUiStallMs = std::max(mStats.maxUiStallMs, gapMs);
    }
    mWasWaiting = waiting;
}

}  // namespace vx::viewer
