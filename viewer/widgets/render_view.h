#pragma once
// The 3D view (DESIGN.md §7 "widgets"): a QVTKOpenGLNativeWidget whose renderer shows the server's
// latest frame as its textured background, with VTK overlays on top (volume outline, orientation
// marker with the patient directions, one implicit-plane widget per clip plane). VTK's camera and
// trackball interactor drive the view; the wheel over a clip plane moves that plane along its normal.
#include <vector>

#include <QVTKOpenGLNativeWidget.h>
#include <vtkNew.h>
#include <vtkSmartPointer.h>

#include "logic/render_client.h"
#include "state/view_state.h"

class vtkActor;
class vtkAnnotatedCubeActor;
class vtkCallbackCommand;
class vtkGenericOpenGLRenderWindow;
class vtkImageData;
class vtkImplicitPlaneWidget2;
class vtkOrientationMarkerWidget;
class vtkOutlineSource;
class vtkRenderer;
class vtkTexture;

namespace vx::viewer {

class RenderView : public QVTKOpenGLNativeWidget {
    Q_OBJECT
public:
    explicit RenderView(QWidget* parent = nullptr);
    ~RenderView() override;

    /// A new series: outline, marker, no clip planes.
    void setVolume(const VolumeGeometry& volume);
    void setCamera(const CameraParams& camera);
    CameraParams camera() const;
    /// Replaces the clip-plane widgets (one per plane, hidden when the plane is off).
    void setClipPlanes(const std::vector<ClipPlane>& planes);
    const std::vector<ClipPlane>& clipPlanes() const { return mPlanes; }
    void showFrame(const Frame& frame);
    void clearFrame();
    /// The size the full-quality frame is rendered at, in device pixels.
    QSize frameSize() const;
    /// Moves the enabled plane hit first by the ray through widget position (x, y) by `notches`
    /// wheel steps along its normal; false when the ray hits no plane inside the volume.
    bool moveClipPlaneUnder(int x, int y, int notches);
    /// Overlays on or off (the outline and marker; the clip widgets follow their planes).
    void setOverlaysVisible(bool visible);
    /// A mouse drag (camera or clip plane) is in progress.
    bool isInteracting() const { return mInteracting; }

signals:
    /// The camera moved; `interacting` while a mouse drag is in progress.
    void cameraChanged(bool interacting);
    void clipPlanesChanged(bool interacting);

protected:
    void resizeEvent(QResizeEvent* event) override;

private:
    static void onStyleEvent(vtkObject* caller, unsigned long eventId, void* clientData, void* callData);
    static void onPlaneEvent(vtkObject* caller, unsigned long eventId, void* clientData, void* callData);
    void syncPlaneWidgets();

    vtkNew<vtkGenericOpenGLRenderWindow> mWindow;
    vtkNew<vtkRenderer> mRenderer;
    vtkNew<vtkTexture> mBackground;
    vtkNew<vtkImageData> mImage;
    vtkNew<vtkOutlineSource> mOutlineSource;
    vtkNew<vtkActor> mOutline;
    vtkNew<vtkAnnotatedCubeActor> mMarkerCube;
    vtkNew<vtkOrientationMarkerWidget> mMarker;
    vtkNew<vtkCallbackCommand> mStyleObserver;
    vtkNew<vtkCallbackCommand> mPlaneObserver;
    std::vector<vtkSmartPointer<vtkImplicitPlaneWidget2>> mPlaneWidgets;
    std::vector<ClipPlane> mPlanes;
    VolumeGeometry mVolume;
    bool mInteracting = false;
};

}  // namespace vx::viewer
