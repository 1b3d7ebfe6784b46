# snakemake -s workflow/Snakefile --profile workflow/profiles/local
cores: 2
keep-going: true
rerun-incomplete: true
printshellcmds: true
