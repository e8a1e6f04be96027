#pragma once
// The viewer's main window: 3D view (centre), series browser and transfer function, rendering
// options and clip planes (right, tabs), the segment panel (left, for a series with a label map),
// render statistics in the status bar. It owns the ViewState and the interactive-versus-still
// policy; the RenderClient does the talking.
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <QElapsedTimer>
#include <QMainWindow>
#include <QTimer>

#include "logic/frame_policy.h"
#include "logic/render_client.h"
#include "state/view_state.h"

class QCheckBox;
class QComboBox;
class QDockWidget;
class QLabel;
class QListWidget;
class QProgressBar;
class QPushButton;
class QTreeWidget;

namespace vx::viewer {

class RenderView;
class SegmentPanel;
class TfEditor;

/// What the window did, for tests and `--stats-out`.
struct SessionStats {
    int framesShown = 0, stillsShown = 0, interactiveShown = 0;
    int staleDropped = 0;         ///< frames that arrived after a newer one was shown
    double maxUiStallMs = 0;      ///< longest gap between 10 ms UI ticks while frames were outstanding
    double waitingMs = 0;         ///< total time with frames outstanding
    double lastStillLatencyMs = 0;
};

class MainWindow : public QMainWindow {
    Q_OBJECT
public:
    explicit MainWindow(QWidget* parent = nullptr);
    ~MainWindow() override;

    /// Connects (a new RenderClient) and lists the catalog: catalogReady() when it is in.
    void connectTo(const net::ClientOptions& options);
    void setConnectionNote(const QString& note);
    const std::vector<net::SeriesSummary>& catalog() const { return mCatalog; }
    /// Opens a series of the catalog: its id, its SeriesInstanceUID, or "*" (the first). False when
    /// there is no such series.
    bool openSeries(const std::string& idOrUid);

    // What the script and the tests drive; each asks for a still frame of the new state.
    void setNamedView(const NamedView& view);
    void rotate(double dAzimuthDeg, double dElevationDeg);
    void addQuickPlane(QuickPlane axis, double fraction);
    void clearClipPlanes();
    /// A preset name (data/presets) or a voxcast.tf/1 file. Throws std::invalid_argument.
    void applyPreset(const std::string& nameOrPath);
    void setMode(net::Mode mode);
    void setShading(bool on);
    void setPreintegration(bool on);
    void setJitter(bool on);
    void setStillStep(float step);

    // Segments (docs/SEGMENTS.md): each throws std::invalid_argument, naming the series' labels,
    // for a label the open series lacks; the panel shows the change and a frame follows it at once
    // (interactive, then the still).
    void setSegmentVisible(int label, bool visible);
    void soloSegment(int label);  ///< view_state.h: soloSegment (the background hidden too)
    void showAllSegments();
    void setSegmentOpacity(int label, double opacity, bool dragging = false);
    void setSegmentColour(int label, const Vec3d& rgb);
    void setColourBySegment(bool on);
    /// One-click navigation: camera, clip plane, the others faded. A server of protocol 1.3 or
    /// later computes it on the real label map (true: asked; navigated() follows with the answer
    /// applied, or errorOccurred()); an older one has no Navigate, and the window computes it at
    /// once on the segments' boxes (view_state.h: navigateTo; false: done). Throws
    /// std::invalid_argument for label 0 or a label the series lacks.
    bool navigateToSegment(int label);

    /// The still frame of the current state is on screen, nothing newer is asked for, and no
    /// navigation is awaited from the server.
    bool isSettled() const;
    const ViewState& state() const { return mState; }
    RenderView* view() const { return mView; }
    TfEditor* tfEditor() const { return mTfEditor; }
    SegmentPanel* segmentPanel() const { return mSegmentPanel; }
    const SessionStats& stats() const { return mStats; }
    const FrameStats& frameStats() const { return mFrameStats; }
    /// The series browser's load bar, for tests.
    const QProgressBar* openProgressBar() const { return mOpenProgress; }

signals:
    void catalogReady();
    void volumeOpened();
    void stillShown();
    /// A navigation to `label` is applied (the server's answer, or the local one).
    void navigated(int label);
    /// A request failed (also shown in the status bar).
    void errorOccurred(QString what);

private:
    void buildUi();
    void onCatalog(std::vector<net::SeriesSummary> series);
    void onVolumeOpened(net::VolumeMeta meta);
    void onLoadProgress(double fraction, QString stage);
    void onFrame(std::shared_ptr<const Frame> frame);
    void onFailed(QString what);
    void onNavigated(const std::string& seriesId, int label, const net::NavigationResult& result);
    /// Shows a navigation applied to mState: the view's camera and planes, the status, a frame.
    void showNavigation(int label, const Navigation& n, const char* where);
    void onViewChanged(bool interacting);
    void onTfEdited(bool dragging);
    void onSegmentsEdited(bool dragging);
    void requestFrame(bool interactive);
    void requestStill();
    void refreshClipList();
    void updateStatus();
    void tick();

    ViewState mState;
    std::unique_ptr<RenderClient> mClient;
    std::vector<net::SeriesSummary> mCatalog;
    FrameSequencer mSequencer;
    InteractivePolicy mPolicy;
    FrameStats mFrameStats;
    SessionStats mStats;
    std::uint64_t mLastStillSequence = 0;
    bool mOpening = false;
    bool mWasWaiting = false;
    bool mDragging = false;  ///< a TF keypoint or an opacity slider is held
    /// The navigation asked of the server and not yet answered: series, label.
    std::optional<std::pair<std::string, int>> mPendingNavigation;
    QTimer mSettleTimer;  ///< a still once the user pauses
    QTimer mTicker;       ///< the UI-responsiveness probe
    QElapsedTimer mSinceTick;
    QElapsedTimer mOpenClock;
    QString mLastFrameNote;

    RenderView* mView = nullptr;
    TfEditor* mTfEditor = nullptr;
    SegmentPanel* mSegmentPanel = nullptr;
    QTreeWidget* mSeriesTree = nullptr;
    QPushButton* mOpenButton = nullptr;
    QProgressBar* mOpenProgress = nullptr;  ///< busy, then the server's LoadProgress
    QLabel* mConnectionLabel = nullptr;
    QComboBox* mPresetCombo = nullptr;
    QComboBox* mModeCombo = nullptr;
    QComboBox* mQualityCombo = nullptr;
    QCheckBox* mShadeCheck = nullptr;
    QCheckBox* mPreintCheck = nullptr;
    QListWidget* mClipList = nullptr;
    QLabel* mStatusLabel = nullptr;
    QDockWidget* mBrowserDock = nullptr;
    QDockWidget* mPanelDock = nullptr;
    QDockWidget* mSegmentDock = nullptr;
};

}  // namespace vx::viewer
