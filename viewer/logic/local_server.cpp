#include "local_server.h"

#include <QCoreApplication>
#include <QDir>
#include <QFileInfo>

#include <csignal>
#include <sys/prctl.h>

namespace vx::viewer {

void ServerProcess::setupChildProcess() {
    // In the child, between fork and exec: SIGTERM (the clean stop) when the viewer's thread dies.
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
}

LocalServer::LocalServer(QString dataDir, QObject* parent) : QObject(parent), mDataDir(std::move(dataDir)) {
    // The server's log (one line per event) goes where the viewer's goes.
    mProcess.setProcessChannelMode(QProcess::ForwardedErrorChannel);
    connect(&mProcess, &QProcess::readyReadStandardOutput, this, &LocalServer::readOutput);
    connect(&mProcess, &QProcess::errorOccurred, this, [this](QProcess::ProcessError) {
        if (!mReady) emit failed("cannot start " + program() + ": " + mProcess.errorString());
    });
    connect(&mProcess, qOverload<int, QProcess::ExitStatus>(&QProcess::finished), this,
            [this](int code, QProcess::ExitStatus) {
                if (!mReady) emit failed(QString("voxcast serve exited with status %1 before it listened").arg(code));
            });
}

LocalServer::~LocalServer() { stop(); }

QString LocalServer::program() const { return QDir(QCoreApplication::applicationDirPath()).filePath("voxcast"); }

void LocalServer::start() {
    if (!QFileInfo(mDataDir).isDir()) {
        emit failed("the data folder " + mDataDir + " does not exist");
        return;
    }
    // Loopback only, port 0: the server picks a free port and prints the endpoint it bound.
    mProcess.start(program(), {"serve", "--listen", "tcp://127.0.0.1:0", "--data", mDataDir});
}

void LocalServer::readOutput() {
    mOutput += mProcess.readAllStandardOutput();
    while (!mReady) {
        const int nl = mOutput.indexOf('\n');
        if (nl < 0) break;
        const QString line = QString::fromUtf8(mOutput.left(nl)).trimmed();
        mOutput.remove(0, nl + 1);
        if (line.startsWith("tcp://") || line.startsWith("ipc://")) {
            mReady = true;
            emit ready(line);
        }
    }
}

void LocalServer::stop() {
    if (mProcess.state() == QProcess::NotRunning) return;
    mProcess.terminate();  // SIGTERM: voxcast serve stops cleanly on it
    if (!mProcess.waitForFinished(10000)) {
        mProcess.kill();
        mProcess.waitForFinished(2000);
    }
}

}  // namespace vx::viewer
