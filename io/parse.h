/*
 * parse.h — kept so that older includes still build: the constraint-file
 * reader is declared in the public header, vsi.h ("Constraint files").
 */
#ifndef VSI_PARSE_H
#define VSI_PARSE_H
#include "vsi.h"
#endif /* VSI_PARSE_H */
