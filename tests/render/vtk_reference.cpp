#include "vtk_reference.h"

#include <chrono>
#include <cmath>
#include <stdexcept>

#include <vtkCamera.h>
#include <vtkColorTransferFunction.h>
#include <vtkFixedPointVolumeRayCastMapper.h>
#include <vtkGPUVolumeRayCastMapper.h>
#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPiecewiseFunction.h>
#include <vtkPointData.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkShortArray.h>
#include <vtkUnsignedCharArray.h>
#include <vtkVolume.h>
#include <vtkVolumeProperty.h>

namespace vx::test {
namespace {

vtkNew<vtkImageData> toVtkImage(const Volume& v) {
    if (v.type() != ScalarType::Int16) throw std::invalid_argument("VTK reference: int16 volumes only");
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c)
            if ((r == c) != (v.indexToPatient.m[r][c] > 0) || (r != c && v.indexToPatient.m[r][c] != 0))
                throw std::invalid_argument("VTK reference: axis-aligned volumes with positive spacing only");
    vtkNew<vtkImageData> img;
    img->SetDimensions(v.dims[0], v.dims[1], v.dims[2]);
    img->SetSpacing(v.indexToPatient.m[0][0], v.indexToPatient.m[1][1], v.indexToPatient.m[2][2]);
    img->SetOrigin(v.indexToPatient.m[0][3], v.indexToPatient.m[1][3], v.indexToPatient.m[2][3]);
    vtkNew<vtkShortArray> scalars;
    const auto& src = v.voxels<std::int16_t>();
    scalars->SetNumberOfValues(static_cast<vtkIdType>(src.size()));
    std::copy(src.begin(), src.end(), scalars->GetPointer(0));
    img->GetPointData()->SetScalars(scalars);
    return img;
}

void toVtkTransferFunction(const TransferFunction& tf, vtkColorTransferFunction* color, vtkPiecewiseFunction* opacity) {
    // Dense samples (every 1 value unit, at most 8192) make VTK's separately interpolated colour and
    // opacity agree with our interpolated pre-multiplied colour.
    const double lo = tf.xMin(), hi = tf.xMax();
    const int n = std::clamp(static_cast<int>(std::ceil(hi - lo)) + 1, 2, 8192);
    for (int i = 0; i < n; ++i) {
        const double x = lo + (hi - lo) * i / (n - 1);
        const Vec4d c = tf.evaluate(x);  // {r, g, b, a}, pre-multiplied
        opacity->AddPoint(x, c.w);
        if (c.w > 0) color->AddRGBPoint(x, c.x / c.w, c.y / c.w, c.z / c.w);
        else color->AddRGBPoint(x, 0, 0, 0);
    }
    opacity->ClampingOn();
    color->ClampingOn();
}

void applyCamera(vtkCamera* cam, const CameraParams& p) {
    cam->SetPosition(p.position.x, p.position.y, p.position.z);
    cam->SetFocalPoint(p.focalPoint.x, p.focalPoint.y, p.focalPoint.z);
    cam->SetViewUp(p.viewUp.x, p.viewUp.y, p.viewUp.z);
    cam->SetViewAngle(p.viewAngleDeg);
    cam->SetClippingRange(p.clippingNear, p.clippingFar);
    cam->SetParallelProjection(p.parallelProjection);
    cam->SetParallelScale(p.parallelScale);
}

}  // namespace

struct VtkVolumeRenderer::Impl {
    vtkNew<vtkImageData> image;
    vtkNew<vtkRenderer> renderer;
    vtkNew<vtkRenderWindow> window;
    vtkNew<vtkVolume> actor;
    vtkSmartPointer<vtkVolumeMapper> mapper;
    VtkMapper mapperKind = VtkMapper::Gpu;
    const TransferFunction* tf = nullptr;  ///< the TF the property was built from
};

VtkVolumeRenderer::VtkVolumeRenderer(const Volume& volume) : mImpl(std::make_unique<Impl>()) {
    vtkNew<vtkImageData> img = toVtkImage(volume);
    mImpl->image->ShallowCopy(img);
    mImpl->renderer->SetBackground(0, 0, 0);
    mImpl->renderer->AddVolume(mImpl->actor);
    mImpl->window->SetOffScreenRendering(1);
    mImpl->window->SetMultiSamples(0);
    mImpl->window->AddRenderer(mImpl->renderer);
}

VtkVolumeRenderer::~VtkVolumeRenderer() = default;

RgbImage VtkVolumeRenderer::render(const VtkScene& s, double* renderMs, double* renderCpuMs) {
    Impl& m = *mImpl;
    if (!m.mapper || m.mapperKind != s.mapper) {
        if (s.mapper == VtkMapper::Gpu) {
            auto gpu = vtkSmartPointer<vtkGPUVolumeRayCastMapper>::New();
            gpu->SetAutoAdjustSampleDistances(0);
            gpu->SetUseJittering(0);
            m.mapper = gpu;
        } else {
            auto fp = vtkSmartPointer<vtkFixedPointVolumeRayCastMapper>::New();
            fp->SetAutoAdjustSampleDistances(0);
            fp->SetImageSampleDistance(1.0f);
            m.mapper = fp;
        }
        m.mapper->SetInputData(m.image);
        m.actor->SetMapper(m.mapper);
        m.mapperKind = s.mapper;
    }
    if (auto* gpu = vtkGPUVolumeRayCastMapper::SafeDownCast(m.mapper)) {
        gpu->SetSampleDistance(static_cast<float>(s.sampleDistanceMm));
    } else if (auto* fp = vtkFixedPointVolumeRayCastMapper::SafeDownCast(m.mapper)) {
        fp->SetSampleDistance(static_cast<float>(s.sampleDistanceMm));
        fp->SetInteractiveSampleDistance(static_cast<float>(s.sampleDistanceMm));
    }
    switch (s.mode) {
        case IntegrationMode::Composite: m.mapper->SetBlendModeToComposite(); break;
        case IntegrationMode::MaximumIntensity: m.mapper->SetBlendModeToMaximumIntensity(); break;
        case IntegrationMode::MinimumIntensity: m.mapper->SetBlendModeToMinimumIntensity(); break;
        case IntegrationMode::AverageIntensity: m.mapper->SetBlendModeToAverageIntensity(); break;
    }
    if (m.tf != s.tf || !m.actor->GetProperty() || m.actor->GetProperty()->GetShade() != (s.shade ? 1 : 0)) {
        vtkNew<vtkColorTransferFunction> color;
        vtkNew<vtkPiecewiseFunction> opacity;
        toVtkTransferFunction(*s.tf, color, opacity);
        vtkNew<vtkVolumeProperty> property;
        property->SetColor(color);
        property->SetScalarOpacity(opacity);
        property->SetScalarOpacityUnitDistance(s.tf->unitDistance());
        property->SetInterpolationTypeToLinear();
        property->SetShade(s.shade ? 1 : 0);
        property->SetAmbient(0.1);
        property->SetDiffuse(0.7);
        property->SetSpecular(0.2);
        property->SetSpecularPower(10.0);
        m.actor->SetProperty(property);
        m.tf = s.tf;
    }
    applyCamera(m.renderer->GetActiveCamera(), s.camera);
    m.window->SetSize(s.width, s.height);

    const double c0 = processCpuMs();
    const auto t0 = std::chrono::steady_clock::now();
    m.window->Render();
    vtkNew<vtkUnsignedCharArray> px;
    m.window->GetPixelData(0, 0, s.width - 1, s.height - 1, 0, px);  // back buffer, RGB
    if (renderMs) *renderMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (renderCpuMs) *renderCpuMs = processCpuMs() - c0;
    if (px->GetNumberOfValues() != vtkIdType(s.width) * s.height * 3)
        throw std::runtime_error("VTK reference: unexpected framebuffer size");
    RgbImage img{s.width, s.height, std::vector<float>(static_cast<std::size_t>(s.width) * s.height * 3)};
    for (int y = 0; y < s.height; ++y)  // VTK's row 0 is the bottom
        for (int x = 0; x < s.width; ++x)
            for (int c = 0; c < 3; ++c)
                img.rgb[(static_cast<std::size_t>(y) * s.width + x) * 3 + c] =
                    px->GetValue((static_cast<vtkIdType>(s.height - 1 - y) * s.width + x) * 3 + c) / 255.0f;
    return img;
}

RgbImage renderWithVtk(const Volume& volume, const VtkScene& s) {
    VtkVolumeRenderer r(volume);
    return r.render(s);
}

Vec3d vtkWorldToImage(const CameraParams& camera, int width, int height, const Vec3d& p) {
    vtkNew<vtkRenderer> renderer;
    applyCamera(renderer->GetActiveCamera(), camera);
    vtkNew<vtkRenderWindow> window;
    window->SetOffScreenRendering(1);
    window->SetSize(width, height);
    window->AddRenderer(renderer);
    renderer->SetWorldPoint(p.x, p.y, p.z, 1.0);
    renderer->WorldToDisplay();
    double d[3];
    renderer->GetDisplayPoint(d);
    return {d[0], height - d[1], d[2]};  // display y runs up from the bottom; ours down from the top
}

}  // namespace vx::test
