// `restir` command line (in progress: subcommands are added as they land).
#include <cstdio>
int main() { std::fprintf(stderr, "restir: not built yet\n"); return 1; }
