#pragma once
// Runs a parsed script (state/script.h) against the main window, one command after another on the
// Qt event loop: commands that change the view return at once (the still frame follows), `open`
// waits for the series, `navigate` for the server's answer, `wait` for its time, `screenshot` for
// the still frame of the current state.
#include <vector>

#include <QObject>
#include <QString>
#include <QTimer>

#include "state/script.h"

namespace vx::viewer {

class MainWindow;

class ScriptRunner : public QObject {
    Q_OBJECT
public:
    /// `stillTimeoutMs`: how long a screenshot waits for its still frame before the script fails.
    ScriptRunner(MainWindow& window, std::vector<ScriptCommand> commands, QString scriptName,
                 int stillTimeoutMs, QObject* parent = nullptr);
    /// Starts with the first command once the catalog is in.
    void start();

signals:
    /// The script ended: 0 after `quit` (or the last line), non-zero after an error (printed).
    void finished(int exitCode);

private:
    void next();
    void run(const ScriptCommand& c);
    void fail(const QString& what);
    void pollScreenshot();

    MainWindow& mWindow;
    std::vector<ScriptCommand> mCommands;
    QString mName;
    int mStillTimeoutMs;
    std::size_t mNext = 0;
    const ScriptCommand* mWaiting = nullptr;  ///< the open, navigate or screenshot in progress
    QTimer mPoll;
    qint64 mWaitStartedMs = 0;
    bool mDone = false;
};

}  // namespace vx::viewer
