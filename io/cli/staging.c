/*
 * staging.c — outputs staged beside their targets and renamed into place
 * together, and the signal thread that can discard them: the two share the
 * stage list, so they live together.
 */
#include "cli.h"

/* The state the signal thread shares with the rest (cli.h). */
atomic_int g_signal;
atomic_int g_phase;
int g_quiet_signals;

typedef struct stage {
    char dir[PATH_MAX];   /* the private staging directory */
    char file[PATH_MAX];  /* where the library writes */
    char final[PATH_MAX]; /* where it goes when every output is written */
    int active;           /* dir exists and is ours */
    int committed;        /* renamed into place */
} stage;

/* Grown as needed (vsi highlights --preview stages a file per image). */
static stage **g_stages; /* each stage on its own: *file pointers stay valid */
static int g_nstages, g_cap_stages;
static pthread_mutex_t g_stage_mu = PTHREAD_MUTEX_INITIALIZER;

/* Removes every file in a staging directory, then the directory. The
 * library writes only plain files there (its own temp file and the output). */
static void remove_stage_dir(const char *dir) {
    for (int attempt = 0; attempt < 5; attempt++) {
        DIR *d = opendir(dir);
        if (!d) return;
        struct dirent *e;
        while ((e = readdir(d)) != NULL) {
            if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0) continue;
            char path[PATH_MAX];
            if ((size_t)snprintf(path, sizeof path, "%s/%s", dir, e->d_name) < sizeof path)
                unlink(path);
        }
        closedir(d);
        if (rmdir(dir) == 0 || errno == ENOENT) return;
    }
}

/* Discards every staging directory not yet committed. Caller holds g_stage_mu. */
static void discard_stages_locked(void) {
    for (int i = 0; i < g_nstages; i++) {
        if (g_stages[i]->active && !g_stages[i]->committed) {
            remove_stage_dir(g_stages[i]->dir);
            g_stages[i]->active = 0;
        }
    }
}

void discard_stages(void) {
    pthread_mutex_lock(&g_stage_mu);
    discard_stages_locked();
    pthread_mutex_unlock(&g_stage_mu);
}

const char *signal_name(int sig) {
    switch (sig) {
    case SIGINT: return "SIGINT";
    case SIGTERM: return "SIGTERM";
    case SIGHUP: return "SIGHUP";
    default: return "signal";
    }
}

/* Seconds on the monotonic clock. */
static double monotonic_seconds(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* A repeat of the first signal within this many seconds is the same
 * request, not a second one: timeout(1) sends its signal to the program and
 * then to its own process group, which holds the program, microseconds
 * apart (docs/cli.md, "Signals"). */
#define SIGNAL_REPEAT_WINDOW 0.25

static void *signal_thread(void *arg) {
    sigset_t set = *(sigset_t *)arg;
    free(arg);
    double first_at = 0;
    for (;;) {
        int sig = 0;
        if (sigwait(&set, &sig) != 0) continue;
        int expected = 0;
        if (atomic_compare_exchange_strong(&g_signal, &expected, sig)) {
            first_at = monotonic_seconds();
            if (!g_quiet_signals) {
                static const char *const what[] = {
                    "stopping before the solve; nothing will be written",
                    "stopping at the next iteration and writing the outputs",
                    "finishing the outputs of the finished solve",
                    "the picture will be discarded when the render ends"};
                int ph = atomic_load(&g_phase);
                char msg[200];
                int n = snprintf(msg, sizeof msg,
                                 "%svsi: %s: %s (again to quit at once, writing "
                                 "nothing)\n",
                                 isatty(STDERR_FILENO) ? "\r\033[K" : "", signal_name(sig),
                                 what[ph >= 0 && ph <= 3 ? ph : 0]);
                if (n > 0) {
                    ssize_t w = write(STDERR_FILENO, msg, (size_t)n);
                    (void)w;
                }
            }
            continue;
        }
        if (sig == expected && monotonic_seconds() - first_at < SIGNAL_REPEAT_WINDOW) continue;
        /* Second signal: nothing partial may remain. The lock waits out a
         * commit in progress (whose outputs are then whole). */
        pthread_mutex_lock(&g_stage_mu);
        discard_stages_locked();
        if (!g_quiet_signals) {
            char msg[96];
            int n = snprintf(msg, sizeof msg, "%svsi: %s again: quit, nothing written\n",
                             isatty(STDERR_FILENO) ? "\r\033[K" : "", signal_name(sig));
            if (n > 0) {
                ssize_t w = write(STDERR_FILENO, msg, (size_t)n);
                (void)w;
            }
        }
        _exit(EXIT_INTERRUPTED);
    }
    return NULL;
}

void setup_signals(void) {
    sigset_t *set = malloc(sizeof *set);
    if (!set) return;
    sigemptyset(set);
    sigaddset(set, SIGINT);
    sigaddset(set, SIGTERM);
    sigaddset(set, SIGHUP);
    sigset_t old;
    if (pthread_sigmask(SIG_BLOCK, set, &old) != 0) {
        free(set);
        return;
    }
    pthread_t th;
    if (pthread_create(&th, NULL, signal_thread, set) != 0) {
        pthread_sigmask(SIG_SETMASK, &old, NULL); /* default handling then */
        free(set);
        return;
    }
    pthread_detach(th);
}

/* Opens a staging directory for the output `final`; *file receives where
 * the library should write. */
int stage_open(const char *final, const char **file, char *err, size_t errlen) {
    const char *slash = strrchr(final, '/');
    const char *base = slash ? slash + 1 : final;
    int dirlen = slash ? (int)(slash - final) : 0;
    stage st;
    memset(&st, 0, sizeof st);
    int n1 = slash ? snprintf(st.dir, sizeof st.dir, "%.*s/.%s.vsi-tmp-%ld", dirlen, final, base,
                              (long)getpid())
                   : snprintf(st.dir, sizeof st.dir, ".%s.vsi-tmp-%ld", base, (long)getpid());
    int n2 = snprintf(st.file, sizeof st.file, "%s/%s", st.dir, base);
    int n3 = snprintf(st.final, sizeof st.final, "%s", final);
    if (n1 < 0 || n2 < 0 || n3 < 0 || (size_t)n1 >= sizeof st.dir || (size_t)n2 >= sizeof st.file ||
        (size_t)n3 >= sizeof st.final) {
        errf(err, errlen, "%s: path too long", final);
        return 0;
    }
    pthread_mutex_lock(&g_stage_mu);
    int made = mkdir(st.dir, 0700) == 0;
    if (!made && errno == EEXIST) { /* left by a killed run that had our pid */
        remove_stage_dir(st.dir);
        made = mkdir(st.dir, 0700) == 0;
    }
    if (!made) {
        int e = errno;
        pthread_mutex_unlock(&g_stage_mu);
        errf(err, errlen, "%s: cannot create a staging directory beside it: %s", final,
             strerror(e));
        return 0;
    }
    st.active = 1;
    if (g_nstages == g_cap_stages) {
        int nc = g_cap_stages ? 2 * g_cap_stages : 8;
        stage **ns = nc < 1000000 ? realloc(g_stages, (size_t)nc * sizeof *ns) : NULL;
        if (!ns) {
            rmdir(st.dir);
            pthread_mutex_unlock(&g_stage_mu);
            errf(err, errlen, "%s: too many outputs (out of memory)", final);
            return 0;
        }
        g_stages = ns;
        g_cap_stages = nc;
    }
    stage *one = malloc(sizeof *one);
    if (!one) {
        rmdir(st.dir);
        pthread_mutex_unlock(&g_stage_mu);
        errf(err, errlen, "%s: out of memory", final);
        return 0;
    }
    *one = st;
    g_stages[g_nstages] = one;
    *file = one->file;
    g_nstages++;
    pthread_mutex_unlock(&g_stage_mu);
    return 1;
}

/* Renames every staged output into place. On a failure the outputs already
 * renamed by this call are removed again and every stage is discarded. */
int commit_stages(char *err, size_t errlen) {
    int ok = 1;
    pthread_mutex_lock(&g_stage_mu);
    for (int i = 0; i < g_nstages && ok; i++) {
        stage *s = g_stages[i];
        if (!s->active || s->committed) continue;
        if (rename(s->file, s->final) != 0) {
            errf(err, errlen, "%s: cannot move the finished file into place: %s", s->final,
                 strerror(errno));
            ok = 0;
            break;
        }
        s->committed = 1;
        rmdir(s->dir);
    }
    if (!ok) {
        for (int i = 0; i < g_nstages; i++)
            if (g_stages[i]->committed) unlink(g_stages[i]->final);
        discard_stages_locked();
    }
    pthread_mutex_unlock(&g_stage_mu);
    return ok;
}

/* A command that cannot be cancelled, once its outputs are staged: a signal
 * received meanwhile means no output (EXIT_INTERRUPTED); else they are
 * committed (EXIT_RUN_FAILED if that fails). 0 when they are in place. */
int finish_uncancellable(void) {
    if (atomic_load(&g_signal)) {
        discard_stages();
        fail_msg("interrupted (%s); nothing written", signal_name(atomic_load(&g_signal)));
        return EXIT_INTERRUPTED;
    }
    char err[1024];
    if (!commit_stages(err, sizeof err)) {
        fail_msg("%s", err);
        return EXIT_RUN_FAILED;
    }
    return 0;
}
