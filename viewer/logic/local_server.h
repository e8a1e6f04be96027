#pragma once
// Local-server mode (`voxcast-viewer --local DIR`, DESIGN.md §1): starts `voxcast serve` from the
// viewer's own bin folder on a free loopback port, reports the endpoint it printed, and stops it
// (SIGTERM, then a wait) when the viewer exits.
#include <QObject>
#include <QProcess>
#include <QString>

namespace vx::viewer {

/// `voxcast serve` as a child that dies with the viewer: a viewer killed outright (SIGKILL, a crash)
/// never leaves a server behind.
class ServerProcess : public QProcess {
protected:
    void setupChildProcess() override;
};

class LocalServer : public QObject {
    Q_OBJECT
public:
    /// `voxcast` is looked for beside the running executable.
    explicit LocalServer(QString dataDir, QObject* parent = nullptr);
    ~LocalServer() override;  ///< stop()
    void start();
    /// SIGTERM, then up to 10 s for the server to finish its work in flight; SIGKILL after that.
    void stop();
    QString program() const;

signals:
    void ready(QString endpoint);
    void failed(QString what);

private:
    void readOutput();
    QString mDataDir;
    ServerProcess mProcess;
    QByteArray mOutput;
    bool mReady = false;
};

}  // namespace vx::viewer
