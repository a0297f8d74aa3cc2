#include "tools/cli.h"

int main(int argc, char** argv) { return soffit::RunCli(argc, argv, SOFFIT_VERSION); }
