// The machine's own two-core scaling and noise, read just before and after a benchmark
// (bench/peers.py runs it; bench/noise.sh builds it and runs it alone).
//
// Two loops, each for SECONDS:
//   compute: a chain of multiply-adds (no memory traffic);
//   memory:  a read-modify-write sweep over a private buffer of MB megabytes per core.
// Time is cut into blocks of 0.2 s that alternate: CPU 0 alone, then CPUs 0 and 1 at once.
// Neighbouring blocks see nearly the same machine, so the ratio of a two-core block's summed
// rate to the one-core block before it is the machine's own 1 -> 2 core scaling of that loop
// at that moment. A memory-bound code cannot scale from one thread to two by more than the
// memory loop does then. Prints one JSON object: per loop the one-core rate (median and
// 10th percentile over the one-core blocks; compute in 10^9 multiply-adds/s, memory in GB/s
// read plus written) and the scaling (median, 10th and 90th percentile over block pairs).
//   usage: noise SECONDS MB
#define _GNU_SOURCE
#include <pthread.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#define BLOCK 0.2
#define MAX_BLOCKS 3000

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + t.tv_nsec * 1e-9;
}

static void sleep_until(double t) {
    double d = t - now();
    if (d <= 0) return;
    struct timespec s = {(time_t)d, (long)((d - (time_t)d) * 1e9)};
    nanosleep(&s, NULL);
}

struct job {
    int cpu;
    int memory;
    int blocks;
    size_t len;  // doubles in the buffer
    double t0;
    double rate[MAX_BLOCKS];  // work per second in each block (0 where the core sat out)
};

static volatile double sink;

static void *run(void *arg) {
    struct job *j = arg;
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(j->cpu, &set);
    sched_setaffinity(0, sizeof set, &set);
    const size_t len = j->len;
    const int memory = j->memory;
    double *buf = NULL;
    if (memory) {
        buf = malloc(len * sizeof *buf);
        for (size_t i = 0; i < len; i++) buf[i] = (double)i;
    }
    double x = 1.0;
    for (int b = 0; b < j->blocks; b++) {
        double end = j->t0 + (b + 1) * BLOCK;
        j->rate[b] = 0.0;
        if (j->cpu != 0 && b % 2 == 0) {
            // A one-core block: CPU 1 sits it out.
            sleep_until(end);
            continue;
        }
        double start = now();
        double work = 0.0;
        while (now() < end) {
            if (memory) {
                for (size_t i = 0; i < len; i++) buf[i] = buf[i] * 1.0000001 + 1e-9;
                work += 16.0 * (double)len;  // bytes read and written
            } else {
                for (int i = 0; i < 100000; i++) x = x * 1.0000001 + 1e-9;
                work += 100000.0;
            }
        }
        double span = now() - start;
        j->rate[b] = span > 0 ? work / span / 1e9 : 0.0;
    }
    sink = x + (buf ? buf[0] : 0.0);
    free(buf);
    return NULL;
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double quantile(double *v, int n, double q) {
    qsort(v, n, sizeof *v, cmp);
    return v[(int)(q * (n - 1) + 0.5)];
}

static struct job jobs[2];

// One loop over `blocks` blocks on `cores` CPUs; prints its JSON member.
static void measure(const char *name, int memory, int cores, int blocks, size_t len) {
    pthread_t th[2];
    double t0 = now() + 0.05;
    for (int c = 0; c < cores; c++) {
        jobs[c].cpu = c;
        jobs[c].memory = memory;
        jobs[c].blocks = blocks;
        jobs[c].len = len;
        jobs[c].t0 = t0;
        pthread_create(&th[c], NULL, run, &jobs[c]);
    }
    for (int c = 0; c < cores; c++) pthread_join(th[c], NULL);
    // Block pairs (one core, then two), from the second pair on: the first holds the
    // buffers' first touch and the threads' start.
    static double one[MAX_BLOCKS / 2], ratio[MAX_BLOCKS / 2];
    int n = 0;
    for (int b = 2; b + 1 < blocks; b += 2) {
        double r1 = jobs[0].rate[b];
        double r2 = jobs[0].rate[b + 1] + (cores == 2 ? jobs[1].rate[b + 1] : 0.0);
        one[n] = r1;
        ratio[n] = r1 > 0 ? r2 / r1 : 0.0;
        n++;
    }
    double med = quantile(one, n, 0.5), p10 = quantile(one, n, 0.1);
    double s50 = quantile(ratio, n, 0.5), s10 = quantile(ratio, n, 0.1),
           s90 = quantile(ratio, n, 0.9);
    printf("\"%s\": {\"one_core\": {\"median\": %.3f, \"p10\": %.3f}, "
           "\"scaling\": {\"median\": %.3f, \"p10\": %.3f, \"p90\": %.3f}, \"pairs\": %d}",
           name, med, p10, s50, s10, s90, n);
}

int main(int argc, char **argv) {
    if (argc != 3) {
        fprintf(stderr, "usage: noise SECONDS MB\n");
        return 2;
    }
    double seconds = atof(argv[1]);
    double mb = atof(argv[2]);
    int blocks = (int)(seconds / BLOCK + 1e-9) & ~1;
    if (blocks < 6 || blocks > MAX_BLOCKS || mb <= 0) {
        fprintf(stderr, "noise: SECONDS must be 1.2 to %g, MB more than 0\n", MAX_BLOCKS * BLOCK);
        return 2;
    }
    size_t len = (size_t)(mb * 1e6 / sizeof(double));
    int cores = sysconf(_SC_NPROCESSORS_ONLN) >= 2 ? 2 : 1;
    printf("{\"seconds_per_loop\": %g, \"buffer_mb\": %g, \"block_s\": %g, \"cores\": %d, ",
           seconds, mb, BLOCK, cores);
    measure("compute", 0, cores, blocks, len);
    printf(", ");
    measure("memory", 1, cores, blocks, len);
    printf("}\n");
    return 0;
}
