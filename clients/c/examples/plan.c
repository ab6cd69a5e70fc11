/* A C client of the planner service: the shortest plan between two configurations.
 *
 *   plan [SERVICE] FROM TO
 *
 * Build (after `cargo build --release --workspace`, from the repository's root):
 *
 *   cc -O2 -Iclients/c/include clients/c/examples/plan.c \
 *      -Ltarget/release -lplanner_client -Wl,-rpath,$PWD/target/release -o plan
 *
 * Against a running `planner serve --graph G [--service SERVICE]`, it prints one JSON
 * document like `planner query --json`'s (a subset of its fields): the steps, the path
 * of ids, each configuration, and the server's graph hash. Exit status as the `planner`
 * command line's: 0 a plan, 1 no plan, 2 a bad request, 3 the service cannot be reached.
 */
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "planner_client.h"

/* The command line's exit status for a status code (docs/api.md, "Exit status"). */
static int exit_status(int code) {
    switch (code) {
    case PLANNER_OK:
        return 0;
    case PLANNER_UNREACHABLE_OTHER_BASE_FACE:
    case PLANNER_UNREACHABLE_OTHER_COMPONENT:
    case PLANNER_NOT_REACHABLE:
    case PLANNER_STEP_LIMIT_EXCEEDED:
    case PLANNER_NO_CONFIG_NEAR_POSE:
    case PLANNER_NO_CAPTURE:
    case PLANNER_NO_CONFIG_IN_REGION:
        return 1;
    case PLANNER_NO_SERVER:
    case PLANNER_TIMEOUT:
    case PLANNER_CONNECTION_LOST:
    case PLANNER_BAD_REPLY:
    case PLANNER_INTERNAL:
        return 3;
    default:
        return 2;
    }
}

/* Reports a failure as the command line does: a JSON document on standard output, the
 * message on standard error. */
static int fail(int code) {
    const char *message = planner_last_error();
    printf("{\"status\":\"%s\",\"code\":%d}\n", planner_status_name(code), code);
    fprintf(stderr, "error: %s\n", message);
    return exit_status(code);
}

static int parse_id(const char *s, uint32_t *id) {
    char *end = NULL;
    unsigned long v = strtoul(s, &end, 10);
    if (*s == '\0' || *end != '\0' || v > UINT32_MAX) {
        return 0;
    }
    *id = (uint32_t)v;
    return 1;
}

int main(int argc, char **argv) {
    const char *service = NULL; /* NULL: the default service, planner/plan */
    uint32_t from, to;
    if (argc == 4) {
        service = argv[1];
    }
    if ((argc != 3 && argc != 4) || !parse_id(argv[argc - 2], &from) ||
        !parse_id(argv[argc - 1], &to)) {
        fprintf(stderr, "usage: %s [SERVICE] FROM TO\n", argv[0]);
        return 2;
    }

    PlannerClient *client = planner_client_connect(service, 2000);
    if (client == NULL) {
        return fail(planner_last_status());
    }

    /* The ids: start with room for 64 and grow once if the plan is longer (the library
     * says how long it is and writes nothing). */
    size_t cap = 64, len = 0;
    uint32_t *path = malloc(cap * sizeof *path);
    int code = path ? planner_plan(client, from, to, path, cap, &len) : PLANNER_BAD_INPUT;
    if (code == PLANNER_BUFFER_TOO_SMALL) {
        cap = len;
        uint32_t *bigger = realloc(path, cap * sizeof *path);
        code = bigger ? planner_plan(client, from, to, (path = bigger), cap, &len)
                      : PLANNER_BAD_INPUT;
    }
    if (code != PLANNER_OK) {
        free(path);
        int status = fail(code);
        planner_client_free(client);
        return status;
    }

    /* The same plan as configurations, through the general question. */
    PlannerQuestion question;
    memset(&question, 0, sizeof question);
    question.start_kind = PLANNER_START_ID;
    question.start = from;
    question.goal_kind = PLANNER_GOAL_ID;
    question.goal = to;
    PlannerConfiguration *configs = malloc(len * sizeof *configs);
    size_t n = 0;
    code = configs ? planner_plan_question(client, &question, configs, len, &n)
                   : PLANNER_BAD_INPUT;
    PlannerInfo info;
    if (code == PLANNER_OK) {
        code = planner_info(client, &info);
    }
    if (code != PLANNER_OK) {
        free(path);
        free(configs);
        int status = fail(code);
        planner_client_free(client);
        return status;
    }

    printf("{\"status\":\"ok\",\"steps\":%zu,\"path\":[", len - 1);
    for (size_t i = 0; i < len; i++) {
        printf("%s%" PRIu32, i ? "," : "", path[i]);
    }
    printf("],\"configurations\":[");
    for (size_t i = 0; i < n; i++) {
        const PlannerConfiguration *c = &configs[i];
        printf("%s{\"id\":%" PRIu32 ",\"base_face\":%" PRIu32 ",\"faces\":[%" PRIu32
               ",%" PRIu32 ",%" PRIu32 "],\"pins\":[",
               i ? "," : "", c->id, c->base_face, c->faces[0], c->faces[1], c->faces[2]);
        for (int p = 0; p < 3; p++) {
            printf("%s[%" PRIu32 ",%" PRIu32 ",%" PRIu32 "]", p ? "," : "", c->pins[p][0],
                   c->pins[p][1], c->pins[p][2]);
        }
        /* %.17g: every double printed so that it reads back to the same value. */
        printf("],\"jaw\":%.17g,\"jaw_critical\":%.17g,\"jaw_usable\":%.17g,"
               "\"x\":%.17g,\"y\":%.17g,\"theta\":%.17g}",
               c->jaw, c->jaw_critical, c->jaw_usable, c->x, c->y, c->theta);
    }
    printf("],\"graph_hash\":\"%016" PRIx64 "\"}\n", info.graph_hash);

    free(path);
    free(configs);
    planner_client_free(client);
    return 0;
}
