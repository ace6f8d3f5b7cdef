"""The bash completion script's text; vfc_hil.cli.completion fills in the @NAME@ parts (each
`case` of words, one arm a line) from the parser and the configuration."""

from __future__ import annotations

from typing import Final

TEMPLATE: Final = r"""
# bash completion for @PROG@, as `@PROG@ completion bash` printed it (docs/cli.md): the
# commands, their options, the shipped configurations and the keys of --set of the installation
# that printed it. Load it with   eval "$(@PROG@ completion bash)"   (in ~/.bashrc), or save it
# as ~/.local/share/bash-completion/completions/@PROG@ and print it again after an upgrade.

_vfc_hil_commands() {  # a command's own commands
    case $1 in
@COMMANDS@
        *) REPLY='' ;;
    esac
}

_vfc_hil_options() {  # a command's options
    case $1 in
@OPTIONS@
        *) REPLY='' ;;
    esac
}

_vfc_hil_takes() {  # what "COMMAND OPTION" takes: a kind, or "words:W,W,..."; '' for a flag
    case $1 in
@TAKES@
        *) REPLY='' ;;
    esac
}

_vfc_hil_positionals() {  # what a command's positional arguments take ("+": the last, again)
    case $1 in
@POSITIONALS@
        *) REPLY='' ;;
    esac
}

_vfc_hil_values() {  # a key's values, where its type has few
    case $1 in
@VALUES@
        *) REPLY='' ;;
    esac
}

_vfc_hil_keys='@KEYS@'
_vfc_hil_configs='@CONFIGS@'
_vfc_hil_suites='@SUITES@'
_vfc_hil_faults='@FAULTS@'

_vfc_hil_words() {  # the words of $1 that start with $2
    mapfile -t COMPREPLY < <(compgen -W "$1" -- "$2")
}

_vfc_hil_files() {  # adds the directories and, unless $2 is dir, the files (yaml: YAML only)
    local f
    while IFS= read -r f; do
        if [[ -d $f || $2 == "" || ($2 == yaml && ($f == *.yaml || $f == *.yml)) ]]; then
            COMPREPLY+=("$f")
        fi
    done < <(compgen -f -- "$1")
    compopt -o filenames 2>/dev/null
}

_vfc_hil_key() {  # KEY.PATH=VALUE: a section at a time, then the key's values
    local cur=$1 key rest
    if [[ $cur == *=* ]]; then
        key=${cur%%=*}
        _vfc_hil_values "$key"
        mapfile -t COMPREPLY < <(compgen -P "$key=" -W "$REPLY" -- "${cur#*=}")
        return
    fi
    local -A next=()
    for key in $_vfc_hil_keys; do
        [[ $key == "$cur"* ]] || continue
        rest=${key:${#cur}}
        if [[ $rest == *.* ]]; then next["$cur${rest%%.*}."]=1; else next["$key="]=1; fi
    done
    COMPREPLY=("${!next[@]}")
    compopt -o nospace 2>/dev/null
}

_vfc_hil() {
    # The line up to the cursor, split at blanks: the command, its options so far, the word.
    local line=${COMP_LINE:0:COMP_POINT} word="" command="" pending="" kind="" head="" w
    local -a words each
    local -i given=0  # the command's positional arguments so far
    read -ra words <<< "$line"
    if [[ -n $line && $line != *[[:space:]] ]]; then
        word=${words[-1]}
        unset 'words[-1]'
    fi
    for w in "${words[@]:1}"; do
        if [[ -n $pending ]]; then  # the value of the option before it
            pending=""
        elif [[ $w == -* ]]; then
            if [[ $w != *=* ]]; then
                _vfc_hil_takes "${command:+$command }$w"
                [[ -n $REPLY ]] && pending=$w
            fi
        else
            _vfc_hil_commands "$command"
            if [[ " $REPLY " == *" $w "* ]]; then
                command=${command:+$command }$w
                given=0
            else
                given+=1
            fi
        fi
    done
    local cur=$word
    if [[ -n $pending ]]; then
        _vfc_hil_takes "${command:+$command }$pending"
        kind=$REPLY
    elif [[ $word == --*=* ]]; then  # --option=value
        _vfc_hil_takes "${command:+$command }${word%%=*}"
        kind=$REPLY
        head=${word%%=*}=
        cur=${word#*=}
    elif [[ $word == -* ]]; then
        kind=options
    else
        _vfc_hil_commands "$command"
        if [[ -n $REPLY ]]; then
            kind=words:${REPLY// /,}
        else
            _vfc_hil_positionals "$command"
            read -ra each <<< "$REPLY"
            if (( ${#each[@]} )) && [[ ${each[-1]} == + ]] && (( given >= ${#each[@]} - 1 )); then
                given=${#each[@]}-2
            fi
            kind=${each[given]-}
            [[ -z $kind && -z $word ]] && kind=options
        fi
    fi
    COMPREPLY=()
    case $kind in
        options) _vfc_hil_options "$command"; _vfc_hil_words "$REPLY" "$cur" ;;
        words:*) w=${kind#words:}; _vfc_hil_words "${w//,/ }" "$cur" ;;
        config) _vfc_hil_words "$_vfc_hil_configs" "$cur"; _vfc_hil_files "$cur" yaml ;;
        suite) _vfc_hil_words "$_vfc_hil_suites" "$cur"; _vfc_hil_files "$cur" yaml ;;
        shipped) _vfc_hil_words "$_vfc_hil_configs $_vfc_hil_suites" "$cur" ;;
        dir) _vfc_hil_files "$cur" dir ;;
        file) _vfc_hil_files "$cur" "" ;;
        key) _vfc_hil_key "$cur" ;;
        fault) _vfc_hil_words "$_vfc_hil_faults" "$cur"; compopt -o nospace 2>/dev/null ;;
    esac
    (( ${#COMPREPLY[@]} )) || return 0
    [[ -n $head ]] && COMPREPLY=("${COMPREPLY[@]/#/$head}")
    # Readline replaces the word from after its last = or : (when COMP_WORDBREAKS has them).
    local breaks=${COMP_WORDBREAKS//[^=:]/}
    if [[ -n $breaks && $word == *[$breaks]* ]]; then
        local cut=${word%"${word##*[$breaks]}"}
        COMPREPLY=("${COMPREPLY[@]#"$cut"}")
    fi
}

complete -F _vfc_hil @PROG@
""".lstrip("\n")
