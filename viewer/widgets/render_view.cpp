#include "render_view.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <QResizeEvent>
#include <vtkActor.h>
#include <vtkAnnotatedCubeActor.h>
#include <vtkCallbackCommand.h>
#include <vtkCamera.h>
#include <vtkGenericOpenGLRenderWindow.h>
#include <vtkImageData.h>
#include <vtkImplicitPlaneRepresentation.h>
#include <vtkImplicitPlaneWidget2.h>
#include <vtkInteractorStyleTrackballCamera.h>
#include <vtkMatrix4x4.h>
#include <vtkObjectFactory.h>
#include <vtkOrientationMarkerWidget.h>
#include <vtkOutlineSource.h>
#include <vtkPolyDataMapper.h>
#include <vtkProperty.h>
#include <vtkRenderWindowInteractor.h>
#include <vtkRenderer.h>
#include <vtkTexture.h>
#include <vtkUnsignedCharArray.h>
#include <vtkPointData.h>

namespace vx::viewer {

namespace {

/// Trackball camera, except that the wheel over a clip plane moves the plane (TR fig. 1).
class ClipAwareStyle : public vtkInteractorStyleTrackballCamera {
public:
    static ClipAwareStyle* New();
    vtkTypeMacro(ClipAwareStyle, vtkInteractorStyleTrackballCamera)  // the macro ends with its own semicolon
    RenderView* view = nullptr;

    void OnMouseWheelForward() override { wheel(+1); }
    void OnMouseWheelBackward() override { wheel(-1); }

private:
    void wheel(int notches) {
        const int* pos = this->Interactor->GetEventPosition();
        // VTK's display y grows upward; the view's API takes widget coordinates (y down).
        const double dpr = view->devicePixelRatioF();
        const int qtX = int(std::lround(pos[0] / dpr));
        const int qtY = int(std::lround((view->frameSize().height() - 1 - pos[1]) / dpr));
        if (view->moveClipPlaneUnder(qtX, qtY, notches)) return;
        if (notches > 0)
            vtkInteractorStyleTrackballCamera::OnMouseWheelForward();
        else
            vtkInteractorStyleTrackballCamera::OnMouseWheelBackward();
    }
};
vtkStandardNewMacro(ClipAwareStyle);

vtkSmartPointer<vtkMatrix4x4> toVtk(const Mat4d& m) {
    auto out = vtkSmartPointer<vtkMatrix4x4>::New();
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) out->SetElement(i, j, m.m[i][j]);
    return out;
}

}  // namespace

RenderView::RenderView(QWidget* parent) : QVTKOpenGLNativeWidget(parent) {
    setRenderWindow(mWindow);
    mWindow->AddRenderer(mRenderer);
    mRenderer->SetBackground(0, 0, 0);
    mBackground->SetInputData(mImage);
    mBackground->InterpolateOn();  // interactive frames are smaller than the view
    mBackground->SetColorModeToDirectScalars();
    mRenderer->SetBackgroundTexture(mBackground);

    vtkNew<vtkPolyDataMapper> outlineMapper;
    outlineMapper->SetInputConnection(mOutlineSource->GetOutputPort());
    mOutline->SetMapper(outlineMapper);
    mOutline->GetProperty()->SetColor(0.95, 0.8, 0.3);
    mOutline->GetProperty()->SetLineWidth(1.5f);
    mOutline->VisibilityOff();
    mRenderer->AddActor(mOutline);

    // LPS patient space: +x left, +y posterior, +z superior.
    mMarkerCube->SetXPlusFaceText("L");
    mMarkerCube->SetXMinusFaceText("R");
    mMarkerCube->SetYPlusFaceText("P");
    mMarkerCube->SetYMinusFaceText("A");
    mMarkerCube->SetZPlusFaceText("S");
    mMarkerCube->SetZMinusFaceText("I");
    mMarkerCube->SetFaceTextScale(0.6);
    mMarkerCube->GetCubeProperty()->SetColor(0.25, 0.35, 0.5);
    mMarker->SetOrientationMarker(mMarkerCube);
    mMarker->SetInteractor(mWindow->GetInteractor());
    mMarker->SetDefaultRenderer(mRenderer);
    mMarker->SetViewport(0.0, 0.0, 0.18, 0.18);
    mMarker->SetEnabled(1);
    mMarker->InteractiveOff();

    vtkNew<ClipAwareStyle> style;
    style->view = this;
    mWindow->GetInteractor()->SetInteractorStyle(style);
    mStyleObserver->SetCallback(&RenderView::onStyleEvent);
    mStyleObserver->SetClientData(this);
    style->AddObserver(vtkCommand::StartInteractionEvent, mStyleObserver);
    style->AddObserver(vtkCommand::InteractionEvent, mStyleObserver);
    style->AddObserver(vtkCommand::EndInteractionEvent, mStyleObserver);
    mPlaneObserver->SetCallback(&RenderView::onPlaneEvent);
    mPlaneObserver->SetClientData(this);
}

RenderView::~RenderView() {
    for (auto& w : mPlaneWidgets) w->Off();
    mMarker->SetEnabled(0);
}

void RenderView::onStyleEvent(vtkObject*, unsigned long eventId, void* clientData, void*) {
    auto* self = static_cast<RenderView*>(clientData);
    if (eventId == vtkCommand::StartInteractionEvent) {
        self->mInteracting = true;
    } else if (eventId == vtkCommand::InteractionEvent) {
        emit self->cameraChanged(true);
    } else if (eventId == vtkCommand::EndInteractionEvent) {
        self->mInteracting = false;
        // A wheel notch is a whole interaction (start, dolly, end): the camera changed too.
        emit self->cameraChanged(false);
    }
}

void RenderView::onPlaneEvent(vtkObject* caller, unsigned long eventId, void* clientData, void*) {
    auto* self = static_cast<RenderView*>(clientData);
    for (std::size_t i = 0; i < self->mPlaneWidgets.size(); ++i) {
        if (self->mPlaneWidgets[i].GetPointer() != caller) continue;
        auto* rep = vtkImplicitPlaneRepresentation::SafeDownCast(self->mPlaneWidgets[i]->GetRepresentation());
        double o[3], n[3];
        rep->GetOrigin(o);
        rep->GetNormal(n);
        self->mPlanes[i].origin = {o[0], o[1], o[2]};
        self->mPlanes[i].normal = normalize(Vec3d{n[0], n[1], n[2]});
    }
    if (eventId == vtkCommand::StartInteractionEvent) {
        self->mInteracting = true;
        return;
    }
    const bool end = eventId == vtkCommand::EndInteractionEvent;
    if (end) self->mInteracting = false;
    emit self->clipPlanesChanged(!end);
}

void RenderView::setVolume(const VolumeGeometry& volume) {
    mVolume = volume;
    mOutlineSource->SetBounds(0, volume.dims[0] - 1, 0, volume.dims[1] - 1, 0, volume.dims[2] - 1);
    mOutline->SetUserMatrix(toVtk(volume.indexToPatient));
    mOutline->VisibilityOn();
    setClipPlanes({});
    clearFrame();
}

void RenderView::setCamera(const CameraParams& c) {
    vtkCamera* cam = mRenderer->GetActiveCamera();
    cam->SetPosition(c.position.x, c.position.y, c.position.z);
    cam->SetFocalPoint(c.focalPoint.x, c.focalPoint.y, c.focalPoint.z);
    cam->SetViewUp(c.viewUp.x, c.viewUp.y, c.viewUp.z);
    cam->SetViewAngle(c.viewAngleDeg);
    cam->SetParallelProjection(c.parallelProjection);
    cam->SetParallelScale(c.parallelScale);
    cam->OrthogonalizeViewUp();
    mRenderer->ResetCameraClippingRange();
    mWindow->Render();
}

CameraParams RenderView::camera() const {
    vtkCamera* cam = mRenderer->GetActiveCamera();
    CameraParams c;
    double v[3];
    cam->GetPosition(v);
    c.position = {v[0], v[1], v[2]};
    cam->GetFocalPoint(v);
    c.focalPoint = {v[0], v[1], v[2]};
    cam->GetViewUp(v);
    c.viewUp = {v[0], v[1], v[2]};
    c.viewAngleDeg = cam->GetViewAngle();
    c.parallelProjection = cam->GetParallelProjection() != 0;
    c.parallelScale = cam->GetParallelScale();
    double range[2];
    cam->GetClippingRange(range);
    c.clippingNear = range[0];
    c.clippingFar = range[1];
    return c;
}

void RenderView::setClipPlanes(const std::vector<ClipPlane>& planes) {
    mPlanes = planes;
    syncPlaneWidgets();
    mWindow->Render();
}

void RenderView::syncPlaneWidgets() {
    while (mPlaneWidgets.size() > mPlanes.size()) {
        mPlaneWidgets.back()->Off();
        mPlaneWidgets.pop_back();
    }
    const auto b = mVolume.valid() ? patientBounds(mVolume) : std::array<double, 6>{-1, 1, -1, 1, -1, 1};
    double bounds[6];
    std::copy(b.begin(), b.end(), bounds);
    while (mPlaneWidgets.size() < mPlanes.size()) {
        auto rep = vtkSmartPointer<vtkImplicitPlaneRepresentation>::New();
        rep->SetPlaceFactor(1.0);
        rep->PlaceWidget(bounds);
        rep->SetDrawOutline(0);  // the volume outline is drawn already
        rep->OutlineTranslationOff();
        rep->ScaleEnabledOff();
        rep->OutsideBoundsOff();
        rep->ConstrainToWidgetBoundsOn();
        // The plane's polygon stays pickable (drag it to push the plane) but barely veils the
        // server's image; it shows more while it is dragged.
        rep->GetPlaneProperty()->SetOpacity(0.04);
        rep->GetSelectedPlaneProperty()->SetOpacity(0.15);
        auto widget = vtkSmartPointer<vtkImplicitPlaneWidget2>::New();
        widget->SetInteractor(mWindow->GetInteractor());
        widget->SetRepresentation(rep);
        widget->AddObserver(vtkCommand::StartInteractionEvent, mPlaneObserver);
        widget->AddObserver(vtkCommand::InteractionEvent, mPlaneObserver);
        widget->AddObserver(vtkCommand::EndInteractionEvent, mPlaneObserver);
        mPlaneWidgets.push_back(widget);
    }
    for (std::size_t i = 0; i < mPlanes.size(); ++i) {
        auto* rep = vtkImplicitPlaneRepresentation::SafeDownCast(mPlaneWidgets[i]->GetRepresentation());
        rep->PlaceWidget(bounds);
        const ClipPlane& p = mPlanes[i];
        rep->SetOrigin(p.origin.x, p.origin.y, p.origin.z);
        rep->SetNormal(p.normal.x, p.normal.y, p.normal.z);
        mPlaneWidgets[i]->SetEnabled(p.enabled ? 1 : 0);
    }
}

bool RenderView::moveClipPlaneUnder(int x, int y, int notches) {
    if (!mVolume.valid() || notches == 0) return false;
    const double dpr = devicePixelRatioF();
    const double dx = x * dpr, dy = frameSize().height() - 1 - y * dpr;
    double p[2][3];
    for (int k = 0; k < 2; ++k) {
        mRenderer->SetDisplayPoint(dx, dy, double(k));
        mRenderer->DisplayToWorld();
        const double* w = mRenderer->GetWorldPoint();
        for (int i = 0; i < 3; ++i) p[k][i] = w[i] / w[3];
    }
    const Vec3d a{p[0][0], p[0][1], p[0][2]}, d = Vec3d{p[1][0], p[1][1], p[1][2]} - a;
    Mat4d patientToIndex;
    if (!invert(mVolume.indexToPatient, patientToIndex)) return false;
    int best = -1;
    double bestT = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < mPlanes.size(); ++i) {
        const ClipPlane& pl = mPlanes[i];
        if (!pl.enabled) continue;
        const double denom = dot(pl.normal, d);
        if (std::abs(denom) < 1e-12) continue;
        const double t = dot(pl.normal, pl.origin - a) / denom;
        if (t < 0 || t > 1 || t >= bestT) continue;
        const Vec3d idx = transformPoint(patientToIndex, a + d * t);
        bool inside = true;
        for (int axis = 0; axis < 3; ++axis)
            inside = inside && idx[axis] >= -0.5 && idx[axis] <= mVolume.dims[std::size_t(axis)] - 0.5;
        if (!inside) continue;
        best = int(i);
        bestT = t;
    }
    if (best < 0) return false;
    // One notch: 1 % of the volume's diameter (about 4 mm on a torso CT).
    ClipPlane& pl = mPlanes[std::size_t(best)];
    const double stepMm = 0.02 * patientRadius(mVolume);
    pl.origin = pl.origin + pl.normal * (stepMm * notches);
    const auto b = patientBounds(mVolume);
    for (int axis = 0; axis < 3; ++axis)
        pl.origin[axis] = std::clamp(pl.origin[axis], b[std::size_t(2 * axis)], b[std::size_t(2 * axis + 1)]);
    syncPlaneWidgets();
    mWindow->Render();
    emit clipPlanesChanged(false);
    return true;
}

void RenderView::showFrame(const Frame& frame) {
    const int w = frame.width, h = frame.height;
    if (w <= 0 || h <= 0 || frame.rgba8.size() != std::size_t(w) * std::size_t(h) * 4) return;
    mImage->SetDimensions(w, h, 1);
    mImage->AllocateScalars(VTK_UNSIGNED_CHAR, 3);
    auto* dst = static_cast<unsigned char*>(mImage->GetScalarPointer());
    // The frame's row 0 is the top; VTK's image row 0 is the bottom. RGB is already over black.
    for (int y = 0; y < h; ++y) {
        const std::uint8_t* src = frame.rgba8.data() + std::size_t(h - 1 - y) * std::size_t(w) * 4;
        unsigned char* row = dst + std::size_t(y) * std::size_t(w) * 3;
        for (int x = 0; x < w; ++x) {
            row[3 * x + 0] = src[4 * x + 0];
            row[3 * x + 1] = src[4 * x + 1];
            row[3 * x + 2] = src[4 * x + 2];
        }
    }
    mImage->Modified();
    mRenderer->TexturedBackgroundOn();
    mWindow->Render();
    update();
}

void RenderView::clearFrame() {
    mRenderer->TexturedBackgroundOff();
    mWindow->Render();
}

QSize RenderView::frameSize() const {
    const double dpr = devicePixelRatioF();
    return {int(std::lround(width() * dpr)), int(std::lround(height() * dpr))};
}

void RenderView::setOverlaysVisible(bool visible) {
    mOutline->SetVisibility(visible && mVolume.valid());
    mMarker->SetEnabled(visible ? 1 : 0);
    if (visible) mMarker->InteractiveOff();
    mWindow->Render();
}

void RenderView::resizeEvent(QResizeEvent* event) {
    QVTKOpenGLNativeWidget::resizeEvent(event);
    emit cameraChanged(false);  // the frame size changed: a new still
}

}  // namespace vx::viewer
