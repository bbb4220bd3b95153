/* fuzz_api_ops.h — the opcodes of fuzz_api.c's input programs, shared with
 * make_api_seeds.c (which writes seed programs from examples/). An
 * opcode byte is taken modulo OP_COUNT. Changing the order invalidates the
 * inputs in tests/fuzz/regressions/api/: append new opcodes at the end. */
#ifndef VSI_FUZZ_API_OPS_H
#define VSI_FUZZ_API_OPS_H
enum {
    OP_POINT,          /* V3 */
    OP_NORMAL,         /* V3 origin, V3 direction, mode, (mode & 1 ? D s, D e, V3 W : V3 normal) */
    OP_SPECULAR,       /* as OP_NORMAL, light */
    OP_CONTOUR,        /* as OP_NORMAL, tangent */
    OP_DOMAIN,         /* V3 min, mode, (mode & 1 ? V3 extent : V3 max) */
    OP_SET_PARAM,      /* key, mode, [value] */
    OP_GET_PARAM,      /* key */
    OP_RESET,          /* - */
    OP_GET_CONSTRAINT, /* index byte */
    OP_INIT_FN,        /* set (bit 0) */
    OP_VALIDATE,       /* with out (bit 0 clear) */
    OP_RENEW,          /* - */
    OP_NULLS,          /* - */
    OP_STRINGS,        /* value byte */
    OP_COUNT
};
/* A double operand (D): a selector byte; 0xC0..0xFF: 8 bytes follow, the
 * IEEE-754 bits most significant byte first. */
#define FUZZ_DOUBLE_RAW 0xC0
#endif
