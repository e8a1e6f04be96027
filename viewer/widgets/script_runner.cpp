#include "script_runner.h"

#include <cstdio>

#include <QApplication>
#include <QDateTime>
#include <QDir>
#include <QFileInfo>
#include <QPixmap>
#include <QWheelEvent>

#include "main_window.h"
#include "render_view.h"

namespace vx::viewer {

ScriptRunner::ScriptRunner(MainWindow& window, std::vector<ScriptCommand> commands, QString scriptName,
                           int stillTimeoutMs, QObject* parent)
    : QObject(parent), mWindow(window), mCommands(std::move(commands)), mName(std::move(scriptName)),
      mStillTimeoutMs(stillTimeoutMs) {
    mPoll.setInterval(20);
    connect(&mPoll, &QTimer::timeout, this, &ScriptRunner::pollScreenshot);
    connect(&mWindow, &MainWindow::volumeOpened, this, [this] {
        if (mWaiting && mWaiting->kind == ScriptCommand::Kind::Open) {
            mWaiting = nullptr;
            next();
        }
    });
    connect(&mWindow, &MainWindow::navigated, this, [this] {
        if (mWaiting && mWaiting->kind == ScriptCommand::Kind::Navigate) {
            mWaiting = nullptr;
            next();
        }
    });
    connect(&mWindow, &MainWindow::errorOccurred, this, [this](const QString& what) {
        // Errors while waiting for a series or a frame end the script; others are only shown.
        if (mWaiting) fail(what);
    });
}

void ScriptRunner::start() { QTimer::singleShot(0, this, &ScriptRunner::next); }

void ScriptRunner::fail(const QString& what) {
    if (mDone) return;
    mDone = true;
    mPoll.stop();
    const int line = mWaiting ? mWaiting->line : (mNext > 0 ? mCommands[mNext - 1].line : 0);
    std::fprintf(stderr, "voxcast-viewer: %s: line %d: %s\n", qPrintable(mName), line, qPrintable(what));
    emit finished(3);
}

void ScriptRunner::next() {
    if (mDone) return;
    if (mNext >= mCommands.size()) {
        mDone = true;
        emit finished(0);
        return;
    }
    const ScriptCommand& c = mCommands[mNext++];
    try {
        run(c);
    } catch (const std::exception& e) {
        fail(e.what());
    }
}

void ScriptRunner::run(const ScriptCommand& c) {
    using K = ScriptCommand::Kind;
    switch (c.kind) {
        case K::Open:
            mWaiting = &c;
            if (!mWindow.openSeries(c.word)) {
                QStringList ids;
                for (const auto& s : mWindow.catalog()) ids << QString::fromStdString(s.id);
                fail("no series '" + QString::fromStdString(c.word) + "' in the catalog (" +
                     (ids.isEmpty() ? QString("it is empty") : ids.join(", ")) + ")");
            }
            return;  // volumeOpened() continues
        case K::View:
            mWindow.setNamedView({c.args[0], c.args[1], c.args.size() > 2 ? c.args[2] : 1.0});
            break;
        case K::Rotate: mWindow.rotate(c.args[0], c.args[1]); break;
        case K::Clip: mWindow.addQuickPlane(parseQuickPlane(c.word), c.args[0]); break;
        case K::ClipOff: mWindow.clearClipPlanes(); break;
        case K::Wheel: {
            // A real wheel event into the 3D view: the same path as the user's mouse.
            RenderView* view = mWindow.view();
            const QPointF pos(c.args[0] * (view->width() - 1), c.args[1] * (view->height() - 1));
            const int notches = int(c.args[2]);
            for (int i = 0; i < std::abs(notches); ++i) {
                QWheelEvent e(pos, view->mapToGlobal(pos.toPoint()), QPoint(), QPoint(0, notches > 0 ? 120 : -120),
                              Qt::NoButton, Qt::NoModifier, Qt::NoScrollPhase, false);
                QApplication::sendEvent(view, &e);
            }
            break;
        }
        case K::Preset: mWindow.applyPreset(c.word); break;
        case K::Mode: mWindow.setMode(c.mode); break;
        case K::Set:
            if (c.word == "shade") mWindow.setShading(c.flag);
            else if (c.word == "preintegrate") mWindow.setPreintegration(c.flag);
            else if (c.word == "jitter") mWindow.setJitter(c.flag);
            else if (c.word == "step") mWindow.setStillStep(float(c.args[0]));
            break;
        case K::Segment: {
            // A label the series lacks throws: next() fails the script with the line's number.
            const int label = c.args.empty() ? 0 : int(c.args[0]);
            if (c.word == "show")
                mWindow.setSegmentVisible(label, true);
            else if (c.word == "hide")
                mWindow.setSegmentVisible(label, false);
            else if (c.word == "solo")
                mWindow.soloSegment(label);
            else if (c.word == "colour")
                mWindow.setColourBySegment(c.flag);
            else
                mWindow.showAllSegments();
            break;
        }
        case K::Navigate:
            // Asked of the server: navigated() continues (an error fails the script); computed
            // here for an older server: done.
            if (mWindow.navigateToSegment(int(c.args[0]))) {
                mWaiting = &c;
                return;
            }
            break;
        case K::Wait: QTimer::singleShot(int(c.args[0]), this, &ScriptRunner::next); return;
        case K::Screenshot:
            mWaiting = &c;
            mWaitStartedMs = QDateTime::currentMSecsSinceEpoch();
            mPoll.start();
            return;
        case K::Quit:
            mDone = true;
            emit finished(0);
            return;
    }
    QTimer::singleShot(0, this, &ScriptRunner::next);
}

void ScriptRunner::pollScreenshot() {
    if (!mWaiting) return;
    if (!mWindow.isSettled()) {
        if (QDateTime::currentMSecsSinceEpoch() - mWaitStartedMs > mStillTimeoutMs)
            fail(QString("no still frame within %1 s for the screenshot").arg(mStillTimeoutMs / 1000.0));
        return;
    }
    mPoll.stop();
    const QString path = QString::fromStdString(mWaiting->word);
    const QFileInfo info(path);
    QDir().mkpath(info.absolutePath());
    // The whole window, the 3D view's OpenGL content included (QWidget::grab renders it).
    const QPixmap shot = mWindow.grab();
    if (shot.isNull() || !shot.save(path, "PNG")) {
        fail("cannot write the screenshot " + path);
        return;
    }
    std::fprintf(stderr, "voxcast-viewer: screenshot %s (%dx%d)\n", qPrintable(path), shot.width(), shot.height());
    mWaiting = nullptr;
    next();
}

}  // namespace vx::viewer
