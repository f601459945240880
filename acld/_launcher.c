/* The `acld` command that `make install` puts in the environment's bin folder in place of
 * pip's console script (built by acld/_launcher.py, which defines ACLD_PYTHON and
 * ACLD_LAUNCHER_MARK).
 *
 * Why: CPython's own start-up (interpreter, site, the script) runs 20-70 ms before any of
 * acld's code; a SIGTERM in that window killed the process silently (-15), a SIGINT killed
 * it or printed a KeyboardInterrupt traceback. A blocked signal mask survives exec: the
 * interpreter starts with SIGINT and SIGTERM blocked, a signal sent meanwhile stays pending,
 * and acld._entry unblocks it once its handlers are in place, in the main thread, before
 * any thread or worker process exists (they inherit the unblocked mask).
 *
 * Only the signals blocked here are unblocked there (named in ACLD_LAUNCHER_BLOCKED, which
 * acld._entry removes from the environment): a mask the caller set is kept, as before.
 */
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#ifndef ACLD_PYTHON
#error "ACLD_PYTHON: the interpreter to run, a C string (acld/_launcher.py defines it)"
#endif
#ifndef ACLD_LAUNCHER_MARK
#error "ACLD_LAUNCHER_MARK: the build's signature, a C string (acld/_launcher.py)"
#endif

/* Read back by acld/_launcher.py to tell whether this build is current. */
const char acld_launcher_mark[] = "acld-launcher:" ACLD_LAUNCHER_MARK;

/* What pip's console script runs. -P: nothing is put in front of sys.path (the current
 * folder would be, for -c), as the script's own folder (bin/) holds no modules. The
 * launcher's argv[0] comes as the first argument and becomes sys.argv[0]. */
static const char ENTRY[] =
    "import sys; sys.argv[0] = sys.argv.pop(1); "
    "from acld._entry import main; sys.exit(main())";

int main(int argc, char **argv)
{
    static const int stopping[] = {SIGINT, SIGTERM};
    sigset_t block, before;
    char blocked[32] = "";
    size_t used = 0;
    char **args;
    int i, n = 0;

    sigemptyset(&block);
    for (i = 0; i < 2; i++)
        sigaddset(&block, stopping[i]);
    if (sigprocmask(SIG_BLOCK, &block, &before) != 0) {
        fprintf(stderr, "acld: error: cannot block SIGINT/SIGTERM (%s)\n", strerror(errno));
        return 127;
    }
    for (i = 0; i < 2; i++)
        if (!sigismember(&before, stopping[i]))
            used += (size_t)snprintf(blocked + used, sizeof blocked - used, "%s%d",
                                     used ? "," : "", stopping[i]);
    if (setenv("ACLD_LAUNCHER_BLOCKED", blocked, 1) != 0) {
        fprintf(stderr, "acld: error: cannot set the environment (%s)\n", strerror(errno));
        return 127;
    }
    args = calloc((size_t)argc + 5, sizeof *args);
    if (args == NULL) {
        fprintf(stderr, "acld: error: out of memory\n");
        return 127;
    }
    /* argv[0] is the interpreter's own path, as a shebang gives it: Python finds its
     * virtual environment (pyvenv.cfg) from it. */
    args[n++] = (char *)ACLD_PYTHON;
    args[n++] = (char *)"-P";
    args[n++] = (char *)"-c";
    args[n++] = (char *)ENTRY;
    args[n++] = argc > 0 ? argv[0] : (char *)"acld";
    for (i = 1; i < argc; i++)
        args[n++] = argv[i];
    args[n] = NULL;
    execv(ACLD_PYTHON, args);
    fprintf(stderr, "acld: error: cannot run the interpreter %s (%s); run `make install` "
                    "again\n", ACLD_PYTHON, strerror(errno));
    return 127;
}
