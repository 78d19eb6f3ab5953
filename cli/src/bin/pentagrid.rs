//! `pentagrid`: reproduce the paper's experiment (`pentagrid paper`) or run a scene file
//! (`pentagrid run SCENE`). See `pentagrid --help`.
#![forbid(unsafe_code)]

fn main() {
    std::process::exit(pentagrid_cli::app::main_with(std::env::args_os()));
}
